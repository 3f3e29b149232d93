//! Fuzzes the scene loader: any bytes must give a scene or an error, never a panic or a hang.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = hopper_dem::scene::load_str(std::path::Path::new("fuzz.ron"), text);
    }
});
