//! The NFF parser on arbitrary text: it returns a scene or an error, never panics,
//! and never allocates what the text only promises (a polygon header's vertex count).
#![no_main]

use accelscope_engine::scene::nff::parse_nff;
use accelscope_engine::scene::SceneError;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    match parse_nff(text, "fuzz.nff") {
        Ok(scene) => {
            // What the parser accepts, the schemes can use: finite, non-empty bounds.
            assert!(!scene.objects.is_empty());
            assert!(scene.bounds.min.is_finite() && scene.bounds.max.is_finite());
        }
        Err(SceneError::Parse { line, msg, .. }) => {
            // Errors name a real line and say what was wrong, on one line.
            assert!(line >= 1 && line <= text.lines().count().max(1));
            assert!(!msg.is_empty() && !msg.contains('\n'), "{msg:?}");
        }
        Err(e) => assert!(!e.to_string().contains('\n'), "{e}"),
    }
});
