//! The bad-input catalogue (project issue #7): every input lrfcal reads, given wrong.
//!
//! Each case writes its files into a fresh temporary folder, runs the built `lrfcal` binary there
//! (or, for inputs the CLI does not read yet, the library function the CLI will call) and asserts:
//! the exit code, that the message names the file / line / view / flag, that nothing panicked, and
//! that a failed run leaves no output or temporary file behind.
//!
//! `docs/bad-input.md` is generated from these cases: `LRFCAL_WRITE_CATALOGUE=1 cargo test
//! --release -p lrfcal-cli --test bad_input` rewrites it; without the variable the test fails when
//! the committed table differs from what the cases produce, so the table cannot drift.

#[path = "bad_input/dataset.rs"]
mod dataset;
#[path = "bad_input/fixtures.rs"]
mod fixtures;
#[path = "bad_input/flags.rs"]
mod flags;
#[path = "bad_input/observations.rs"]
mod observations;
#[path = "bad_input/results.rs"]
mod results;
#[path = "bad_input/scans.rs"]
mod scans;

use fixtures::*;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Every case, in the catalogue's order (by topic).
fn cases() -> Vec<Case> {
    let mut v = flags::cases();
    v.extend(observations::cases());
    v.extend(results::cases());
    v.extend(dataset::cases());
    v.extend(scans::cases());
    v
}

fn snapshot(dir: &Path) -> BTreeSet<PathBuf> {
    let mut out = BTreeSet::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        if let Ok(rd) = std::fs::read_dir(&d) {
            for e in rd.flatten() {
                let p = e.path();
                if p.is_dir() {
                    stack.push(p.clone());
                }
                out.insert(p.strip_prefix(dir).map(Path::to_path_buf).unwrap_or(p));
            }
        }
    }
    out
}

struct Row {
    input: &'static str,
    what: &'static str,
    command: String,
    message: String,
    code: String,
}

fn one_line(s: &str) -> String {
    let s = s
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join(" / ");
    let s = s.replace('|', "\\|");
    if s.chars().count() > 400 {
        format!("{}...", s.chars().take(400).collect::<String>())
    } else {
        s
    }
}

fn run_case(i: usize, case: &Case, failures: &mut Vec<String>) -> Row {
    let tmp = tempfile::tempdir().expect("tempdir");
    let dir = tmp.path();
    for (name, bytes) in &case.files {
        let p = dir.join(name);
        std::fs::create_dir_all(p.parent().expect("parent")).expect("mkdir");
        std::fs::write(&p, bytes).expect("write");
    }
    let before = snapshot(dir);
    let (code, message, command) = match &case.run {
        Run::Cli(args) => {
            let out = Command::new(env!("CARGO_BIN_EXE_lrfcal"))
                .args(args)
                .current_dir(dir)
                .output()
                .expect("run lrfcal");
            let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
            let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
            let code = out.status.code().unwrap_or(-1);
            // the table shows stderr, and the warnings of a successful run
            let msg = if code == 0 {
                // the warnings of the summary ("warnings" then "  - ..." lines) and stderr
                let mut w: Vec<&str> = stdout
                    .lines()
                    .skip_while(|l| l.trim() != "warnings")
                    .skip(1)
                    .take_while(|l| l.starts_with("  - "))
                    .collect();
                w.extend(stderr.lines());
                w.join("\n")
            } else {
                stderr.clone()
            };
            if stderr.contains("panicked") || stdout.contains("panicked") {
                failures.push(format!("case {i} ({}): panicked: {stderr}", case.what));
            }
            let full = format!("{stderr}\n{stdout}");
            for n in &case.needles {
                if !full.contains(n) {
                    failures.push(format!(
                        "case {i} ({}): output lacks {n:?}: {full}",
                        case.what
                    ));
                }
            }
            (code, msg, format!("`lrfcal {}`", args.join(" ")))
        }
        Run::Lib(label, f) => {
            let r = std::panic::catch_unwind(|| f(dir));
            let (code, msg) = match r {
                Ok(Ok(w)) => (0, w.join("\n")),
                Ok(Err(e)) => (1, e),
                Err(_) => {
                    failures.push(format!("case {i} ({}): panicked", case.what));
                    (-1, "panicked".into())
                }
            };
            // paths in library messages are absolute: show them relative to the case folder
            let prefix = format!("{}/", dir.display());
            let msg = msg.replace(&prefix, "");
            for n in &case.needles {
                if !msg.contains(n) {
                    failures.push(format!(
                        "case {i} ({}): message lacks {n:?}: {msg}",
                        case.what
                    ));
                }
            }
            if case.needles.is_empty() && !msg.is_empty() {
                failures.push(format!(
                    "case {i} ({}): expected no warning: {msg}",
                    case.what
                ));
            }
            (code, msg, format!("`{label}`"))
        }
    };
    if code != case.code {
        failures.push(format!(
            "case {i} ({}): exit {code}, expected {}: {message}",
            case.what, case.code
        ));
    }
    let after = snapshot(dir);
    let created: Vec<_> = after
        .difference(&before)
        .filter(|p| !case.outputs.iter().any(|o| Path::new(o) == p.as_path()))
        .collect();
    if !created.is_empty() {
        failures.push(format!(
            "case {i} ({}): left files behind: {created:?}",
            case.what
        ));
    }
    let code = match (&case.run, code) {
        (Run::Cli(_), c) => c.to_string(),
        (Run::Lib(..), 0) => "Ok".into(),
        (Run::Lib(..), _) => "Err".into(),
    };
    Row {
        input: case.input,
        what: case.what,
        command,
        message: one_line(&message),
        code,
    }
}

fn catalogue(rows: &[Row]) -> String {
    let mut s = String::from(
        "# Bad-input catalogue\n\n\
         Generated by `crates/lrfcal-cli/tests/bad_input.rs` (do not edit by hand): \
         `LRFCAL_WRITE_CATALOGUE=1 cargo test --release -p lrfcal-cli --test bad_input`. \
         The test runs every case in CI and fails when this table no longer matches \
         (numbers aside: columns and fitted values may move).\n\n\
         Each case runs in a fresh folder; paths are relative to it. For every case the test \
         asserts the exit code, that the message names the file / line / view / flag, that \
         nothing panicked and that no output or temporary file is left behind after a failure.\n\n\
         Exit codes of `lrfcal`: **0** success (warnings are printed), **1** bad input (a file \
         or a value, including observations the library refuses: image or board size, a view's \
         corner count), **2** usage (unknown flag, value that does not parse: clap), **3** \
         calibration failed (too few usable views, degenerate geometry, numerical or laser \
         failure).\n\n\
         Rows whose command is a library call are inputs the CLI does not read yet (dataset \
         folders, scan files): the call shown is the one the CLI's dataset path uses; **Ok** / \
         **Err** is its result.\n\n\
         | # | input | case | command | message | exit |\n|---|---|---|---|---|---|\n",
    );
    for (i, r) in rows.iter().enumerate() {
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} |\n",
            i + 1,
            r.input,
            r.what,
            r.command,
            r.message,
            r.code
        ));
    }
    s
}

fn digits_blanked(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    let mut in_digits = false;
    for ch in s.chars() {
        if ch.is_ascii_digit() {
            if !in_digits {
                out.push('#');
            }
            in_digits = true;
        } else {
            in_digits = false;
            out.push(ch);
        }
    }
    out
}

#[test]
fn bad_input_catalogue() {
    let cases = cases();
    assert!(cases.len() >= 30, "the catalogue needs at least 30 cases");
    let mut failures = Vec::new();
    let rows: Vec<Row> = cases
        .iter()
        .enumerate()
        .map(|(i, c)| run_case(i + 1, c, &mut failures))
        .collect();
    let table = catalogue(&rows);
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/bad-input.md");
    if std::env::var_os("LRFCAL_WRITE_CATALOGUE").is_some() {
        std::fs::create_dir_all(path.parent().expect("docs")).expect("mkdir docs");
        std::fs::write(&path, &table).expect("write docs/bad-input.md");
    } else {
        match std::fs::read_to_string(&path) {
            // numbers (columns, fitted values) may move with the simulator or the solver: the
            // table is compared with every digit run replaced, the rest must match exactly
            Ok(old) if digits_blanked(&old) == digits_blanked(&table) => {}
            Ok(_) => failures.push(
                "docs/bad-input.md is out of date: regenerate it with LRFCAL_WRITE_CATALOGUE=1 \
                 cargo test --release -p lrfcal-cli --test bad_input"
                    .into(),
            ),
            Err(e) => failures.push(format!("docs/bad-input.md: {e}")),
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
}

/// Found by the `scan` fuzz target (fuzz/crashes/scan/, first byte = the target's format
/// selector): `parse_pcd` panics on a header with `COUNT 0` for a coordinate field (it slices past
/// the record in lrf/io.rs `Scalar::read`) and on a huge `COUNT` (`size * count` overflows: a
/// panic with overflow checks, a wrong record length without). The fix belongs to the lrf
/// branch: reject `COUNT 0` for x, y, z and use checked arithmetic for the record length, with
/// errors naming the file and the field.
#[test]
fn pcd_header_crashes_found_by_fuzzing_are_errors() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let cases: [(&str, &[u8]); 2] = [
        (
            "count-zero",
            include_bytes!("../../../fuzz/crashes/scan/pcd-count-zero"),
        ),
        (
            "count-overflow",
            include_bytes!("../../../fuzz/crashes/scan/pcd-count-overflow"),
        ),
    ];
    for (name, bytes) in cases {
        let p = tmp.path().join(format!("{name}.pcd"));
        std::fs::write(&p, &bytes[1..]).expect("write");
        match std::panic::catch_unwind(|| lrfcal::lrf::io::read_scan(&p)) {
            Ok(Err(e)) => assert!(e.to_string().contains(name), "{e}"),
            Ok(Ok(s)) => panic!("{name}: accepted, {} points", s.points.len()),
            Err(_) => panic!("{name}: parse_pcd panicked"),
        }
    }
}
