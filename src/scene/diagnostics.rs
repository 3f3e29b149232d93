//! Scene errors and warnings: each names the file, and the line and column (syntax) or the
//! field path (meaning), and says how to fix it.

use miette::{Diagnostic, NamedSource, SourceSpan};
use std::fmt;
use std::path::PathBuf;

/// One problem found in a scene's meaning, at a field path such as `classes[1].material`.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Problem {
    /// Field path inside the scene, e.g. `walls[2].radius`.
    pub path: String,
    /// What is wrong, with the offending value.
    pub message: String,
    /// How to fix it, when there is something specific to say.
    pub help: Option<String>,
}

impl Problem {
    /// A problem without specific help.
    pub fn new(path: impl Into<String>, message: impl Into<String>) -> Problem {
        Problem { path: path.into(), message: message.into(), help: None }
    }

    /// Adds a fix.
    pub fn help(mut self, help: impl Into<String>) -> Problem {
        self.help = Some(help.into());
        self
    }
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.path, self.message)?;
        if let Some(h) = &self.help {
            write!(f, " (fix: {h})")?;
        }
        Ok(())
    }
}

/// Why a scene cannot be run.
#[derive(Debug, thiserror::Error, Diagnostic)]
pub enum SceneError {
    /// The file cannot be read. Fix: check the path.
    #[error("{path}: cannot read scene file: {reason}")]
    #[diagnostic(code(scene::unreadable))]
    Unreadable {
        /// The file.
        path: PathBuf,
        /// The operating system's reason.
        reason: String,
    },
    /// The file is not valid RON for a scene (syntax, unknown or missing field, wrong type).
    #[error("{path}:{line}:{col}: {message}{}", help.as_ref().map(|h| format!(" (fix: {h})")).unwrap_or_default())]
    #[diagnostic(code(scene::syntax))]
    Syntax {
        /// The file.
        path: PathBuf,
        /// Line, 1-based.
        line: usize,
        /// Column, 1-based.
        col: usize,
        /// What the parser said.
        message: String,
        /// How to fix it.
        help: Option<String>,
        /// The file's text, for the snippet.
        #[source_code]
        src: NamedSource<String>,
        /// Where in the text.
        #[label("here")]
        span: SourceSpan,
    },
    /// The file parses but its meaning is wrong; every problem found is listed.
    #[error("{path}: {} problem{} in the scene:\n{}", problems.len(), if problems.len() == 1 { "" } else { "s" }, list(problems))]
    #[diagnostic(code(scene::invalid))]
    Invalid {
        /// The file.
        path: PathBuf,
        /// The problems, in file order.
        problems: Vec<Problem>,
    },
}

fn list(problems: &[Problem]) -> String {
    problems.iter().map(|p| format!("  - {p}")).collect::<Vec<_>>().join("\n")
}

impl SceneError {
    /// Builds a syntax error from ron's error, with a snippet and a fix where one is known.
    pub fn from_ron(path: PathBuf, text: &str, err: ron::error::SpannedError) -> SceneError {
        let (line, col) = (err.position.line.max(1), err.position.col.max(1));
        let offset = line_col_to_offset(text, line, col);
        let message = err.code.to_string();
        let help = syntax_help(&err.code);
        SceneError::Syntax {
            src: NamedSource::new(path.display().to_string(), text.to_string()),
            span: SourceSpan::new(offset.into(), 1usize),
            path,
            line,
            col,
            message,
            help,
        }
    }
}

fn syntax_help(code: &ron::Error) -> Option<String> {
    use ron::Error as E;
    match code {
        E::NoSuchStructField { expected, found, .. } => Some(match closest(found, expected.iter().copied()) {
            Some(c) => format!("did you mean `{c}`?"),
            None => format!("remove `{found}`"),
        }),
        E::NoSuchEnumVariant { expected, found, .. } => {
            closest(found, expected.iter().copied()).map(|c| format!("did you mean `{c}`?"))
        }
        E::MissingStructField { field, .. } => Some(format!("add `{field}: ...`")),
        E::DuplicateStructField { field, .. } => Some(format!("give `{field}` once")),
        _ => None,
    }
}

/// The candidate within a few edits of `found`, if any.
pub fn closest<'a>(found: &str, candidates: impl Iterator<Item = &'a str>) -> Option<&'a str> {
    candidates
        .map(|c| (edit_distance(found, c), c))
        .min_by_key(|(d, _)| *d)
        .filter(|(d, _)| *d <= 2.max(found.len() / 3))
        .map(|(_, c)| c)
}

/// "did you mean `x`? (known: ...)" for the closest candidate, else the list of candidates.
pub fn suggest<'a>(found: &str, candidates: impl Iterator<Item = &'a str> + Clone) -> String {
    let all: Vec<&str> = candidates.clone().collect();
    match closest(found, candidates) {
        Some(c) => format!("did you mean `{c}`? (known: {})", all.join(", ")),
        None => format!("known: {}", all.join(", ")),
    }
}

/// Levenshtein distance, for suggestions.
pub fn edit_distance(a: &str, b: &str) -> usize {
    let a: Vec<char> = a.chars().collect();
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.iter().enumerate() {
        let mut cur = vec![i + 1; b.len() + 1];
        for (j, cb) in b.iter().enumerate() {
            let sub = prev[j] + usize::from(ca != cb);
            cur[j + 1] = sub.min(prev[j + 1] + 1).min(cur[j] + 1);
        }
        prev = cur;
    }
    prev[b.len()]
}

fn line_col_to_offset(text: &str, line: usize, col: usize) -> usize {
    let mut offset = 0;
    for (i, l) in text.split_inclusive('\n').enumerate() {
        if i + 1 == line {
            let within: usize = l.chars().take(col.saturating_sub(1)).map(char::len_utf8).sum();
            return (offset + within).min(text.len().saturating_sub(1));
        }
        offset += l.len();
    }
    text.len().saturating_sub(1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn suggestions_find_near_names() {
        assert!(suggest("cok", ["coke", "steel"].into_iter()).contains("did you mean `coke`"));
        assert!(!suggest("zzzzzz", ["coke", "steel"].into_iter()).contains("did you mean"));
        assert_eq!(edit_distance("kitten", "sitting"), 3);
    }
}
