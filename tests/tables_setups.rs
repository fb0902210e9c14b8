//! `accelscope tables --setup` and `--fit`: set-ups by name, the precedence of the
//! single options over `--setup` over a table's default, and the fit's ranking.

mod common;

use serde_json::Value;
use std::process::Command;

fn tables(args: &[&str]) -> Value {
    let out = common::stdout_of(
        Command::new(env!("CARGO_BIN_EXE_accelscope"))
            .arg("tables")
            .args(["--quick", "--format", "json"])
            .args(args),
        &format!("tables {}", args.join(" ")),
    );
    serde_json::from_slice(&out).expect("tables JSON")
}

fn measured(v: &Value) -> Vec<f64> {
    v["tables"][0]["cells"]
        .as_array()
        .expect("cells")
        .iter()
        .map(|c| c["measured"].as_f64().expect("measured"))
        .collect()
}

/// Table 2 at 400 rays per cell with `args` after.
fn table2(args: &[&str]) -> Value {
    tables(&[&["--table", "2", "--rays", "400"], args].concat())
}

#[test]
fn a_named_set_up_equals_the_same_single_options() {
    let by_name = table2(&["--setup", "camera+mailbox+refined"]);
    assert_eq!(by_name["tables"][0]["setup"], "camera+mailbox+refined");
    let by_options = table2(&[
        "--ray-kind",
        "camera",
        "--mailbox",
        "on",
        "--octree-leaf",
        "refined",
    ]);
    assert_eq!(by_options["tables"][0]["setup"], "camera+mailbox+refined");
    assert_eq!(measured(&by_name), measured(&by_options));
    // A single option refines the named set-up; the names it leaves out keep the
    // table's default.
    let refined = table2(&["--setup", "camera+mailbox", "--mailbox", "off"]);
    let default = accelscope::engine::setups::default_setup(2).name(2);
    let leaf = default.rsplit('+').next().expect("a leaf rule");
    assert_eq!(
        refined["tables"][0]["setup"],
        format!("camera+no-mailbox+{leaf}")
    );
    // The regime overrides everything.
    let regime = table2(&["--setup", "camera+mailbox", "--regime", "paper"]);
    assert_eq!(regime["tables"][0]["setup"], "regime");
}

/// `--fit` runs every set-up, so a set-up option beside it is refused, not ignored.
#[test]
fn the_fit_refuses_set_up_options() {
    for extra in [
        &["--setup", "random"][..],
        &["--mailbox", "on"],
        &["--regime", "paper"],
    ] {
        let out = Command::new(env!("CARGO_BIN_EXE_accelscope"))
            .args(["tables", "--fit", "--quick", "--table", "1"])
            .args(extra)
            .output()
            .expect("runs");
        assert!(!out.status.success(), "{extra:?} was taken");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("cannot be used with"), "{extra:?}: {err}");
    }
}

#[test]
fn an_unknown_set_up_word_is_refused_with_the_words() {
    let out = Command::new(env!("CARGO_BIN_EXE_accelscope"))
        .args(["tables", "--quick", "--table", "1", "--setup", "random+bvh"])
        .output()
        .expect("runs");
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("'bvh'") && err.contains("extrema"), "{err}");
}

/// The fit ranks every candidate by its median |relative deviation| from the printed
/// cells (the paper's own values), lowest first.
#[test]
fn the_fit_ranks_the_candidates_on_the_printed_rows() {
    let out = common::stdout_of(
        Command::new(env!("CARGO_BIN_EXE_accelscope")).args([
            "tables", "--fit", "--quick", "--table", "1", "--rays", "300", "--format", "json",
        ]),
        "tables --fit",
    );
    let v: Value = serde_json::from_slice(&out).expect("fit JSON");
    let fits = v[0]["fits"].as_array().expect("fits");
    assert_eq!(
        fits.len(),
        7,
        "table 1: 3 ray kinds × mailbox, and the regime"
    );
    let devs: Vec<f64> = fits
        .iter()
        .map(|f| f["median_abs_dev"].as_f64().expect("dev"))
        .collect();
    assert!(devs.windows(2).all(|w| w[0] <= w[1]), "{devs:?}");
    let default = v[0]["default"].as_str().expect("default");
    assert!(fits.iter().any(|f| f["setup"] == default), "{default}");
    // Each candidate's cells are the printed n = 1000 row, with the paper's values.
    for f in fits {
        let cells = f["cells"].as_array().expect("cells");
        assert_eq!(cells.len(), 6);
        for c in cells {
            let (n, rho, paper) = (
                c[0].as_u64().unwrap(),
                c[1].as_f64().unwrap(),
                c[3].as_f64().unwrap(),
            );
            assert_eq!(n, 1000);
            assert_eq!(
                accelscope::engine::tables::paper_value(1, 1000, rho),
                Some(paper)
            );
        }
    }
}

/// Every N_I and leaves-only N_S cell carries the THEORY.md prediction for its set-up,
/// and it tracks the measurement where the spheres do not crowd (ρ ≤ 0.05); traversal
/// steps, which the model does not count, carry none.
#[test]
fn each_cell_carries_the_prediction_for_its_set_up() {
    let v = tables(&["--table", "1,2,4", "--rays", "3000"]);
    let tabs = v["tables"].as_array().expect("tables");
    for t in tabs {
        let steps = t["setup"].as_str().expect("setup").contains("steps");
        for c in t["cells"].as_array().expect("cells") {
            let m = c["measured"].as_f64().expect("measured");
            match c["predicted"].as_f64() {
                None => assert!(steps, "table {} lacks a prediction: {c}", t["table"]),
                Some(p) => {
                    assert!(!steps, "steps have no prediction: {c}");
                    if c["rho"].as_f64().expect("rho") <= 0.05 {
                        assert!((m / p - 1.0).abs() < 0.12, "table {}: {c}", t["table"]);
                    }
                }
            }
        }
    }
    // Table 4's default counts steps; its leaves-only variant is predicted.
    let leaves = tables(&["--table", "4", "--rays", "3000", "--setup", "leaves"]);
    for c in leaves["tables"][0]["cells"].as_array().expect("cells") {
        let (m, p) = (
            c["measured"].as_f64().expect("m"),
            c["predicted"].as_f64().expect("p"),
        );
        assert!((m / p - 1.0).abs() < 0.12, "{c}");
    }
}

/// The recorded output of the `<!-- snapshot: cmd -->` block of `doc`, and the text
/// from that block on.
fn snapshot<'a>(doc: &'a str, cmd: &str) -> (&'a str, &'a str) {
    let from = doc
        .split(&format!("<!-- snapshot: {cmd} -->"))
        .nth(1)
        .unwrap_or_else(|| panic!("no snapshot of {cmd}"));
    (from.split("<!-- end -->").next().unwrap_or(from), from)
}

/// REPRODUCTION.md's prose about the fit quotes the recorded fit: each table's bullet
/// names its default set-up's median deviation as the snapshot of `tables --fit` shows
/// it, and each default there is the engine's.
#[test]
fn the_fit_prose_quotes_the_recorded_fit() {
    let doc = common::reproduction_md();
    let (snap, after) = snapshot(&doc, "accelscope tables --fit --rays 10000");
    for t in 1..=5u32 {
        let section = snap
            .split(&format!("### Table {t}:"))
            .nth(1)
            .expect("a table in the snapshot");
        let row = section
            .lines()
            .find(|l| l.ends_with("| default |"))
            .expect("a default row");
        let cols: Vec<&str> = row.split('|').map(str::trim).collect();
        let (setup, pct) = (cols[1], cols[2]);
        assert_eq!(
            setup,
            accelscope::engine::setups::default_setup(t).name(t),
            "table {t}"
        );
        let bullet = after
            .split(&format!("- **Table {t} ("))
            .nth(1)
            .and_then(|s| s.split("\n- ").next())
            .expect("a bullet for the table");
        assert!(
            bullet.contains(pct),
            "table {t}: the bullet should quote {pct}: {bullet}"
        );
    }
}

/// The count of full-table cells whose prediction is within 10% of the measurement,
/// as REPRODUCTION.md states it, is the count in its recorded full run.
#[test]
fn the_prediction_prose_counts_the_recorded_cells() {
    let doc = common::reproduction_md();
    let (snap, _) = snapshot(&doc, "accelscope tables --rays 50000 --seed 1");
    let mut counts = Vec::new();
    for t in 1..=3u32 {
        let section = snap
            .split(&format!("### Table {t}:"))
            .nth(1)
            .and_then(|s| s.split("### Table").next())
            .expect("a table");
        let (mut within, mut all) = (0, 0);
        for cell in section
            .lines()
            .filter(|l| l.starts_with("| 1") || l.starts_with("| 2") || l.starts_with("| 5"))
            .flat_map(|l| l.split('|').skip(2))
        {
            let (Some(m), Some(p)) = (
                cell.split_whitespace()
                    .next()
                    .and_then(|v| v.parse::<f64>().ok()),
                cell.split('{')
                    .nth(1)
                    .and_then(|v| v.trim_end_matches(['}', ' ']).parse::<f64>().ok()),
            ) else {
                continue;
            };
            all += 1;
            if (m / p - 1.0).abs() <= 0.10 {
                within += 1;
            }
        }
        assert_eq!(all, 42, "table {t}: 7 rows of 6 cells");
        counts.push(within);
    }
    let claim = format!(
        "within 10% of the measurement in {} of 42 cells of Table 1, {} of 42 of Table 2 and {} of 42 of Table 3",
        counts[0], counts[1], counts[2]
    );
    common::assert_doc_says(&doc, &claim);
}
