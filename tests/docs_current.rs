//! The numbers in the docs come from the tool. Each block
//!
//! ```text
//! <!-- run: accelscope ARGS -->
//! …output…
//! <!-- end -->
//! ```
//!
//! in `docs/*.md` is the output of that command; this test reruns every `run:` block
//! (they are seeded and deterministic) and fails if a doc is stale. `snapshot:` blocks
//! (timings, long runs) are regenerated but not compared. To refresh the docs:
//! `ACCELSCOPE_UPDATE_DOCS=1 cargo test --release --test docs_current` (with
//! `ACCELSCOPE_UPDATE_SNAPSHOTS=1` as well to rerun the snapshots).

use std::path::Path;
use std::process::Command;

mod common;

fn run(args: &str) -> String {
    let argv: Vec<&str> = args.split_whitespace().collect();
    let stdout = common::stdout_of(
        Command::new(env!("CARGO_BIN_EXE_accelscope"))
            .args(&argv)
            .current_dir(env!("CARGO_MANIFEST_DIR")),
        &format!("accelscope {args}"),
    );
    String::from_utf8(stdout).expect("utf-8 output")
}

/// Returns the doc with every block refreshed, and the stale `run:` blocks.
fn refresh(text: &str, snapshots: bool) -> (String, Vec<String>) {
    let mut out = String::new();
    let mut stale = Vec::new();
    let mut rest = text;
    while let Some(i) = rest.find("<!-- ") {
        let (head, tail) = rest.split_at(i);
        out.push_str(head);
        let Some(close) = tail.find("-->") else {
            out.push_str(tail);
            return (out, stale);
        };
        let marker = &tail[5..close].trim();
        let after = &tail[close + 3..];
        let kind = if marker.starts_with("run: accelscope ") {
            Some(true)
        } else if marker.starts_with("snapshot: accelscope ") {
            Some(false)
        } else {
            None
        };
        let (Some(checked), Some(end)) = (kind, after.find("<!-- end -->")) else {
            out.push_str(&tail[..close + 3]);
            rest = after;
            continue;
        };
        let args = marker
            .split_once("accelscope ")
            .map(|x| x.1)
            .unwrap_or_default();
        let old = after[..end].trim_start_matches('\n');
        let requires_shared = args.contains("../shared");
        let shared_present = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../shared")
            .exists();
        let new = if (checked || snapshots) && (!requires_shared || shared_present) {
            let fresh = format!("```text\n{}```\n", run(args));
            if checked && fresh != old {
                stale.push(args.to_string());
            }
            fresh
        } else {
            if requires_shared && !shared_present {
                eprintln!("skipping `accelscope {args}`: ../shared not found");
            }
            old.to_string()
        };
        out.push_str(&tail[..close + 3]);
        out.push('\n');
        out.push_str(&new);
        out.push_str("<!-- end -->");
        rest = &after[end + "<!-- end -->".len()..];
    }
    out.push_str(rest);
    (out, stale)
}

#[test]
fn docs_match_a_fresh_run() {
    let update = std::env::var_os("ACCELSCOPE_UPDATE_DOCS").is_some();
    let snapshots = std::env::var_os("ACCELSCOPE_UPDATE_SNAPSHOTS").is_some();
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs");
    let mut checked = 0;
    let mut all_stale = Vec::new();
    for name in ["REPRODUCTION.md", "PERFORMANCE.md"] {
        let path = dir.join(name);
        let Ok(text) = std::fs::read_to_string(&path) else {
            continue;
        };
        let (new, stale) = refresh(&text, snapshots);
        checked += text.matches("<!-- run: ").count();
        if update {
            std::fs::write(&path, new).expect("write doc");
        } else {
            all_stale.extend(stale.into_iter().map(|s| format!("{name}: accelscope {s}")));
        }
    }
    assert!(checked > 0, "no `run:` blocks found in docs/");
    assert!(
        all_stale.is_empty(),
        "stale doc blocks (refresh with ACCELSCOPE_UPDATE_DOCS=1):\n{}",
        all_stale.join("\n")
    );
}
