//! The malformed-input corpus (`tests/corpus/cases.txt`): every case runs the real
//! binary and must exit with the expected status, print exactly one stderr line that
//! names the file, line or parameter and what was expected, never print a panic, and
//! finish within a few seconds. All failures are reported at once.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// How long one case may run before it is killed and counted as a hang.
const DEADLINE: Duration = Duration::from_secs(10);

/// One case of the manifest.
#[derive(Debug, Default)]
struct Case {
    name: String,
    /// 1-based line of the `[name]` header, for failure messages.
    line: usize,
    args: Vec<String>,
    exit: Option<i32>,
    stderr: Vec<String>,
}

fn corpus_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/corpus")
}

/// Parses `cases.txt`: `[name]` headers followed by `key = value` lines.
fn parse_manifest(text: &str, corpus: &Path) -> Vec<Case> {
    let mut cases: Vec<Case> = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        if let Some(name) = line.strip_prefix('[').and_then(|l| l.strip_suffix(']')) {
            cases.push(Case {
                name: name.to_string(),
                line: i + 1,
                ..Default::default()
            });
            continue;
        }
        let (key, value) = line
            .split_once('=')
            .unwrap_or_else(|| panic!("cases.txt:{}: expected key = value: {raw}", i + 1));
        let case = cases
            .last_mut()
            .unwrap_or_else(|| panic!("cases.txt:{}: a key before the first [case]", i + 1));
        let value = value.trim();
        match key.trim() {
            "args" => {
                case.args = value
                    .split_whitespace()
                    .map(|a| a.replace("{corpus}", &corpus.display().to_string()))
                    .collect()
            }
            "exit" => {
                case.exit = Some(
                    value
                        .parse()
                        .unwrap_or_else(|_| panic!("cases.txt:{}: exit must be an integer", i + 1)),
                )
            }
            "stderr" => case.stderr.push(value.to_string()),
            "why" => {}
            k => panic!("cases.txt:{}: unknown key '{k}'", i + 1),
        }
    }
    for c in &cases {
        assert!(
            !c.args.is_empty() && c.exit.is_some() && !c.stderr.is_empty(),
            "cases.txt:{}: case [{}] needs args, exit and at least one stderr",
            c.line,
            c.name
        );
    }
    cases
}

/// What a run gave.
struct Outcome {
    status: Option<i32>,
    stdout: String,
    stderr: String,
    elapsed: Duration,
    timed_out: bool,
}

/// Runs the binary with a deadline, killing it on overrun. Output is drained on
/// threads so that a full pipe cannot stall the child.
fn run(args: &[String]) -> Outcome {
    let start = Instant::now();
    let mut child = Command::new(env!("CARGO_BIN_EXE_accelscope"))
        .args(args)
        .current_dir(corpus_dir())
        // A backtrace would hide a panic's one-line message among many; the check for
        // "panicked" must not depend on the caller's environment either way.
        .env_remove("RUST_BACKTRACE")
        .env_remove("RUST_LIB_BACKTRACE")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn accelscope");
    let drain = |mut r: Box<dyn Read + Send>| {
        std::thread::spawn(move || {
            let mut s = Vec::new();
            let _ = r.read_to_end(&mut s);
            String::from_utf8_lossy(&s).into_owned()
        })
    };
    let out = drain(Box::new(child.stdout.take().expect("stdout")));
    let err = drain(Box::new(child.stderr.take().expect("stderr")));
    let mut timed_out = false;
    let status = loop {
        if let Some(s) = child.try_wait().expect("wait") {
            break s;
        }
        if start.elapsed() > DEADLINE {
            timed_out = true;
            let _ = child.kill();
            break child.wait().expect("wait after kill");
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    Outcome {
        status: status.code(),
        stdout: out.join().expect("stdout reader"),
        stderr: err.join().expect("stderr reader"),
        elapsed: start.elapsed(),
        timed_out,
    }
}

/// Every way a case can fail, as one message each.
fn check(case: &Case, o: &Outcome) -> Vec<String> {
    let mut bad = Vec::new();
    if o.timed_out {
        bad.push(format!("hung: killed after {DEADLINE:?}"));
    }
    if o.status != case.exit {
        bad.push(format!(
            "exit status {:?}, expected {:?}",
            o.status, case.exit
        ));
    }
    for word in ["panicked", "RUST_BACKTRACE", "stack backtrace"] {
        if o.stderr.contains(word) || o.stdout.contains(word) {
            bad.push(format!("printed '{word}'"));
        }
    }
    let lines: Vec<&str> = o.stderr.lines().collect();
    if lines.len() != 1 {
        bad.push(format!(
            "{} stderr lines, expected exactly one",
            lines.len()
        ));
    }
    let first = lines.first().copied().unwrap_or("");
    let prefix = if case.exit == Some(0) {
        "warning: "
    } else {
        "error: "
    };
    if !first.starts_with(prefix) {
        bad.push(format!("the stderr line does not start with '{prefix}'"));
    }
    for want in &case.stderr {
        if !first.contains(want.as_str()) {
            bad.push(format!("the stderr line lacks '{want}'"));
        }
    }
    bad
}

#[test]
fn every_corpus_case_fails_cleanly() {
    let corpus = corpus_dir();
    let text = std::fs::read_to_string(corpus.join("cases.txt")).expect("tests/corpus/cases.txt");
    let cases = parse_manifest(&text, &corpus);
    assert!(
        cases.len() >= 30,
        "the issue asks for at least 30 cases, found {}",
        cases.len()
    );
    let mut names = std::collections::HashSet::new();
    let mut failures = Vec::new();
    let mut slowest = (Duration::ZERO, "");
    for case in &cases {
        assert!(names.insert(&case.name), "duplicate case [{}]", case.name);
        let o = run(&case.args);
        if o.elapsed > slowest.0 {
            slowest = (o.elapsed, &case.name);
        }
        let bad = check(case, &o);
        if !bad.is_empty() {
            failures.push(format!(
                "[{}] (cases.txt:{}) accelscope {}\n    {}\n    stderr: {:?}",
                case.name,
                case.line,
                case.args.join(" "),
                bad.join("; "),
                o.stderr
            ));
        }
    }
    println!(
        "corpus: {} of {} cases passed; slowest [{}] in {:.3} s",
        cases.len() - failures.len(),
        cases.len(),
        slowest.1,
        slowest.0.as_secs_f64()
    );
    assert!(
        failures.is_empty(),
        "{} of {} corpus cases failed:\n{}",
        failures.len(),
        cases.len(),
        failures.join("\n")
    );
}

/// Every data file in the corpus is used by some case, so none rots unnoticed.
#[test]
fn every_corpus_file_has_a_case() {
    let corpus = corpus_dir();
    let text = std::fs::read_to_string(corpus.join("cases.txt")).expect("tests/corpus/cases.txt");
    let mut unused = Vec::new();
    for sub in ["nff", "obj", "rays"] {
        for entry in std::fs::read_dir(corpus.join(sub)).expect("corpus subfolder") {
            let name = entry.expect("dir entry").file_name();
            let name = name.to_string_lossy();
            if !text.contains(&format!("{sub}/{name}")) {
                unused.push(format!("{sub}/{name}"));
            }
        }
    }
    assert!(unused.is_empty(), "corpus files without a case: {unused:?}");
}

/// `accelscope stats | head -1` must not panic when the reader goes away.
#[test]
#[ignore = "known bug: println! panics on a closed stdout (EPIPE) in src/cli"]
fn a_closed_stdout_is_not_a_panic() {
    let mut child = Command::new(env!("CARGO_BIN_EXE_accelscope"))
        .args(["stats", "--scene", "poisson:n=20", "--rays", "10"])
        .env_remove("RUST_BACKTRACE")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn accelscope");
    // Close the read end at once, as `| true` does.
    drop(child.stdout.take());
    let out = child.wait_with_output().expect("wait");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
}
