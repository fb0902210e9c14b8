//! The OBJ loader (accelscope's line check, then tobj) on arbitrary text, through a
//! file as the loader reads one. The line check is meant to catch every input that
//! makes tobj panic, so a "tobj panicked" error counts as a crash here too.
#![no_main]

use accelscope_engine::scene::obj::load_obj;
use libfuzzer_sys::fuzz_target;
use std::path::PathBuf;

fn scratch() -> PathBuf {
    let dir = if std::path::Path::new("/dev/shm").is_dir() {
        PathBuf::from("/dev/shm")
    } else {
        std::env::temp_dir()
    };
    dir.join(format!("accelscope-fuzz-{}.obj", std::process::id()))
}

fuzz_target!(|data: &[u8]| {
    let path = scratch();
    if std::fs::write(&path, data).is_err() {
        return;
    }
    match load_obj(&path) {
        Ok(scene) => {
            assert!(!scene.objects.is_empty());
            assert!(scene.bounds.min.is_finite() && scene.bounds.max.is_finite());
        }
        Err(e) => {
            let msg = e.to_string();
            assert!(!msg.contains("panicked"), "{msg}");
            assert!(!msg.contains('\n'), "{msg:?}");
        }
    }
});
