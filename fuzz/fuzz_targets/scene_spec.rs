//! The scene-spec parser on arbitrary strings: an error or a spec whose `Display`
//! parses back to the same spec, never a panic.
#![no_main]

use accelscope_engine::scene::SceneSpec;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    match text.parse::<SceneSpec>() {
        Ok(spec) => {
            let written = spec.to_string();
            // Paths are kept verbatim (trimmed); generator specs are written in full.
            if matches!(spec, SceneSpec::Poisson(_) | SceneSpec::Triangles(_)) {
                let again: SceneSpec = written
                    .parse()
                    .unwrap_or_else(|e| panic!("{written:?} (from {text:?}) does not parse: {e}"));
                assert_eq!(again, spec, "{text:?} -> {written:?}");
            }
        }
        Err(e) => {
            let msg = e.to_string();
            assert!(!msg.is_empty());
        }
    }
});
