//! Every `shaders/*.wgsl` is parsed and validated with naga; all failures are reported
//! at once. Files whose first line says `standalone` are validated as they are; the
//! others as the renderer loads them (`shader_source`: the constants generated from
//! Rust, then `shaders/common.wgsl`, then the file).

use accelscope::app::render::shader_source;

use std::path::PathBuf;

#[test]
fn every_shader_parses_and_validates() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("shaders");
    let mut entries: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("shaders/")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "wgsl"))
        .collect();
    entries.sort();
    assert!(
        entries.len() >= 7,
        "expected the shaders in {}",
        dir.display()
    );
    let mut failures = Vec::new();
    for path in &entries {
        let body = std::fs::read_to_string(path).expect("read shader");
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let standalone = body
            .lines()
            .next()
            .is_some_and(|l| l.contains("standalone"));
        let source = if standalone {
            body.clone()
        } else if name == "common.wgsl" {
            // On its own: what every other shader starts with.
            shader_source("")
        } else {
            shader_source(&body)
        };
        let module = match naga::front::wgsl::parse_str(&source) {
            Ok(m) => m,
            Err(e) => {
                failures.push(format!(
                    "{name}: parse error:\n{}",
                    e.emit_to_string(&source)
                ));
                continue;
            }
        };
        let mut v = naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::default(),
        );
        if let Err(e) = v.validate(&module) {
            failures.push(format!(
                "{name}: validation error:\n{}",
                e.emit_to_string(&source)
            ));
        }
    }
    assert!(
        failures.is_empty(),
        "{} shader(s) failed:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

#[test]
fn renderer_embeds_every_shader_file() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("shaders");
    for e in std::fs::read_dir(&dir).expect("shaders/").flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if name == "common.wgsl" || name == "blit.wgsl" {
            continue;
        }
        assert!(
            accelscope::app::render::SHADERS
                .iter()
                .any(|(n, _)| *n == name),
            "{name} is not embedded in app::render::SHADERS"
        );
    }
}
