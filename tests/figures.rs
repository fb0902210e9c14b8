//! `accelscope figure` run as a user would: a real PNG of the requested size with
//! something drawn on it, and a one-line error with exit code 2 for a path that
//! cannot be written.

use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_accelscope"))
}

/// A fresh directory under the target's temp dir, unique to this test.
fn temp_dir(name: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("figures-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("create temp dir");
    d
}

/// Decodes a PNG into (width, height, RGB(A) bytes, channels).
fn decode(path: &Path) -> (u32, u32, Vec<u8>, usize) {
    let file = std::fs::File::open(path).expect("open the PNG");
    let decoder = png::Decoder::new(std::io::BufReader::new(file));
    let mut reader = decoder.read_info().expect("a valid PNG header");
    let mut buf = vec![0; reader.output_buffer_size().expect("buffer size")];
    let info = reader.next_frame(&mut buf).expect("a valid PNG frame");
    buf.truncate(info.buffer_size());
    (info.width, info.height, buf, info.color_type.samples())
}

#[test]
fn figure7_writes_a_png_of_the_requested_size() {
    let dir = temp_dir("fig7");
    let out = dir.join("figure7.png");
    let run = bin()
        .args([
            "figure", "7", "--rays", "50", "--width", "640", "--height", "400", "--out",
        ])
        .arg(&out)
        .output()
        .expect("run accelscope");
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(
        run.status.success(),
        "exit {:?}; stderr: {}",
        run.status.code(),
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(
        stdout.contains(&out.display().to_string()),
        "prints where it wrote: {stdout}"
    );
    let (w, h, px, channels) = decode(&out);
    assert_eq!((w, h), (640, 400));
    assert_eq!(px.len(), 640 * 400 * channels);
    // Not a blank canvas: a white background with a good share of drawn pixels and
    // more than two colours (text, curves, band, markers).
    let pixels: Vec<&[u8]> = px.chunks(channels).collect();
    let background = pixels.iter().filter(|p| p[..3] == [255, 255, 255]).count();
    assert!(background > pixels.len() / 2, "mostly white background");
    let drawn = pixels.len() - background;
    assert!(drawn > pixels.len() / 50, "only {drawn} drawn pixels");
    let mut colours: Vec<[u8; 3]> = pixels.iter().map(|p| [p[0], p[1], p[2]]).collect();
    colours.sort_unstable();
    colours.dedup();
    assert!(colours.len() > 16, "only {} colours", colours.len());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn unwritable_path_is_a_one_line_error_with_exit_code_2() {
    let dir = temp_dir("bad");
    let out = dir.join("no-such-dir").join("figure7.png");
    let run = bin()
        .args(["figure", "7", "--rays", "10", "--out"])
        .arg(&out)
        .output()
        .expect("run accelscope");
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(2), "stderr: {stderr}");
    assert!(!stderr.contains("panicked"), "no panic: {stderr}");
    assert_eq!(stderr.trim_end().lines().count(), 1, "one line: {stderr}");
    assert!(stderr.starts_with("error: "), "{stderr}");
    assert!(stderr.contains("figure7.png"), "names the path: {stderr}");
    assert!(!out.exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn unknown_figure_number_is_a_usage_error() {
    let run = bin()
        .args(["figure", "9", "--out", "x.png"])
        .output()
        .expect("run accelscope");
    assert_eq!(run.status.code(), Some(2));
    assert!(!Path::new("x.png").exists());
}
