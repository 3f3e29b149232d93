//! The RON dialect of every input file (scenes and shapes), owned below both readers.

/// RON options for scene and shape files: `Some(x)` may be written as plain `x`.
pub fn ron_options() -> ron::Options {
    ron::Options::default().with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME)
}
