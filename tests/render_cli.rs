//! `accelscope render` end to end: it writes a PNG, and without an adapter it exits
//! non-zero with the remedy instead of panicking.

use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_accelscope"))
}

/// `accelscope render` over a small scene with every backend disabled, `args` added,
/// writing to a temporary PNG named after `what`.
fn render_without_adapter(what: &str, args: &[&str]) -> std::process::Output {
    let out_png =
        std::env::temp_dir().join(format!("accelscope-{what}-{}.png", std::process::id()));
    bin()
        .env("WGPU_BACKEND", "")
        .args(["render", "--scene", "poisson:n=50,rho=0.05,r=1,seed=1"])
        .args(args)
        .args(["--size", "64x64", "--out"])
        .arg(&out_png)
        .output()
        .expect("run accelscope")
}

#[test]
fn no_adapter_gives_the_remedy_and_a_nonzero_exit() {
    let out = render_without_adapter("noadapter", &[]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "exit status {:?}", out.status);
    assert!(stderr.contains("no GPU adapter found"), "stderr: {stderr}");
    assert!(stderr.contains("mesa-vulkan-drivers"), "stderr: {stderr}");
    assert!(!stderr.contains("panicked"), "stderr: {stderr}");
    assert_eq!(
        stderr.trim().lines().count(),
        1,
        "one line expected: {stderr}"
    );
}

#[test]
fn render_writes_a_png_or_skips_without_adapter() {
    let out_png =
        std::env::temp_dir().join(format!("accelscope-render-{}.png", std::process::id()));
    // Without a runtime dir (a shell with no login session) Mesa would print two
    // errors; a successful render prints only where it wrote.
    let out = bin()
        .env_remove("XDG_RUNTIME_DIR")
        .args([
            "render",
            "--scene",
            "poisson:n=300,rho=0.05,r=1,seed=7",
            "--scheme",
            "grid",
            "--d",
            "3",
            "--ray=-8,-1,2,0.9,0.1,-0.2",
            "--cells",
            "visited",
            "--size",
            "320x200",
            "--out",
        ])
        .arg(&out_png)
        .output()
        .expect("run accelscope");
    let stderr = String::from_utf8_lossy(&out.stderr);
    if !out.status.success() && stderr.contains("no GPU adapter found") {
        if std::env::var("ACCELSCOPE_REQUIRE_ADAPTER").as_deref() == Ok("1") {
            panic!("ACCELSCOPE_REQUIRE_ADAPTER=1 but: {stderr}");
        }
        eprintln!("skipping: {stderr}");
        return;
    }
    assert!(out.status.success(), "stderr: {stderr}");
    assert!(
        !stderr.contains("XDG_RUNTIME_DIR") && stderr.trim().lines().count() == 1,
        "stderr: {stderr}"
    );
    let bytes = std::fs::read(&out_png).expect("png written");
    assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n"));
    // The ray and its visited cells fill the frame, seen from the side: with the
    // camera fitted to the whole scene they were a speck in an empty image.
    let mut reader = png::Decoder::new(std::io::Cursor::new(&bytes))
        .read_info()
        .expect("png header");
    let mut buf = vec![0; reader.output_buffer_size().expect("size")];
    let info = reader.next_frame(&mut buf).expect("png data");
    let px: Vec<&[u8]> = buf[..info.buffer_size()].chunks(4).collect();
    let background = px[0];
    let drawn = px.iter().filter(|p| *p != &background).count();
    assert!(
        drawn * 10 > px.len(),
        "only {drawn} of {} pixels drawn",
        px.len()
    );
    let _ = std::fs::remove_file(&out_png);
}

#[test]
fn bad_arguments_name_what_was_expected() {
    let out = bin()
        .args(["render", "--size", "0x10", "--out", "/tmp/never.png"])
        .output()
        .expect("run accelscope");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(stderr.contains("--size"), "stderr: {stderr}");
    let out = bin()
        .args(["render", "--ray", "1,2,3", "--out", "/tmp/never.png"])
        .output()
        .expect("run accelscope");
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--ray"));
}

/// Negative numbers are values, not flags, in every comma-separated numeric option:
/// without an adapter the command gets as far as the adapter, never to a usage error.
#[test]
fn negative_numbers_in_ray_and_camera_parse() {
    let out = render_without_adapter(
        "negative",
        &["--ray", "-15,0,0,1,0,0", "--camera", "-30,-4,-20,0,0,0,45"],
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("no GPU adapter found"), "stderr: {stderr}");
    assert!(!stderr.contains("unexpected argument"), "stderr: {stderr}");
}

/// A preset prefix that two presets share is refused with both names, before any
/// window opens.
#[test]
fn an_ambiguous_preset_is_refused_with_the_names() {
    let out = bin()
        .env("WGPU_BACKEND", "")
        .args(["--preset", "100k"])
        .output()
        .expect("run accelscope");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "stderr: {stderr}");
    assert!(stderr.contains("names 2 presets"), "stderr: {stderr}");
    assert!(
        stderr.contains("heatmap") && stderr.contains("stress"),
        "{stderr}"
    );
}

/// A heat maximum that means nothing is refused with the value, not drawn.
#[test]
fn a_heat_max_that_is_not_positive_is_refused() {
    for v in ["-5", "0", "NaN", "inf"] {
        let out = bin()
            .args([
                "render",
                "--scene",
                "poisson:n=50,rho=0.05,r=1,seed=1",
                "--heatmap",
                "n_i",
                "--heat-max",
                v,
                "--size",
                "64x64",
                "--out",
                "/nonexistent/x.png",
            ])
            .output()
            .expect("run accelscope");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{v}: {stderr}");
        assert!(
            stderr.contains("--heat-max") && stderr.contains("> 0"),
            "{v}: {stderr}"
        );
    }
}
