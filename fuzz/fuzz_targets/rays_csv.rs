//! The rays-file parser on arbitrary text: rays with finite origins and unit, finite
//! directions, or an error naming a line; never a panic.
#![no_main]

use accelscope_engine::rays::{parse_rays_csv, RaysError};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    match parse_rays_csv(text, "fuzz.csv") {
        Ok(rays) => {
            for r in &rays {
                assert!(r.origin.is_finite() && r.dir.is_finite(), "{r:?}");
                assert!((r.dir.length() - 1.0).abs() < 1e-3, "{r:?}");
            }
        }
        Err(RaysError::Line { line, msg, .. }) => {
            assert!(line >= 1 && line <= text.lines().count().max(1));
            assert!(!msg.contains('\n'), "{msg:?}");
        }
        Err(RaysError::File { .. }) => {}
        // Parsing text sizes no ray set: these come from the count checks only.
        Err(e @ (RaysError::Empty { .. } | RaysError::TooLarge(_))) => {
            panic!("parse_rays_csv gave a count error: {e}")
        }
    }
});
