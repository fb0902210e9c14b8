//! `accelscope render` end to end: it writes a PNG, and without an adapter it exits
//! non-zero with the remedy instead of panicking.

use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_accelscope"))
}

#[test]
fn no_adapter_gives_the_remedy_and_a_nonzero_exit() {
    let out_png =
        std::env::temp_dir().join(format!("accelscope-noadapter-{}.png", std::process::id()));
    let out = bin()
        .env("WGPU_BACKEND", "")
        .args([
            "render",
            "--scene",
            "poisson:n=50,rho=0.05,r=1,seed=1",
            "--size",
            "64x64",
            "--out",
        ])
        .arg(&out_png)
        .output()
        .expect("run accelscope");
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
    let out = bin()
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
    let bytes = std::fs::read(&out_png).expect("png written");
    assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n"));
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
