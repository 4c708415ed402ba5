//! One set of commands for every laser (issue 20): `--lrf 1d|2d|3d` on calibrate, detect,
//! simulate, study, validate and report; no `lrf` subcommand in the help; the old `lrfcal lrf
//! calibrate|simulate|study` spellings still work for one release, print a one-line note naming
//! the new spelling and give the same files and numbers as the new one.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_lrfcal");

fn run(args: &[&str]) -> Output {
    Command::new(BIN).args(args).output().expect("run lrfcal")
}

fn ok(args: &[&str]) -> (String, String) {
    let o = run(args);
    let (out, err) = (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    );
    assert!(o.status.success(), "lrfcal {args:?} failed:\n{err}\n{out}");
    (out, err)
}

fn tmp(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("lrfcal-flag-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("tmp");
    d
}

fn s(p: &Path) -> String {
    p.to_string_lossy().into_owned()
}

#[test]
fn help_has_no_lrf_subcommand_and_every_command_takes_lrf() {
    let (help, _) = ok(&["--help"]);
    assert!(
        !help.lines().any(|l| l.trim_start().starts_with("lrf ")),
        "`lrf` listed in the help:\n{help}"
    );
    for cmd in [
        "calibrate",
        "detect",
        "simulate",
        "study",
        "validate",
        "report",
    ] {
        let (h, _) = ok(&[cmd, "--help"]);
        assert!(h.contains("--lrf <LRF>"), "{cmd} --help has no --lrf:\n{h}");
        assert!(h.contains("1d") && h.contains("3d"), "{cmd}: {h}");
    }
    // a kind that does not exist is a usage error naming the values
    let o = run(&["calibrate", "--lrf", "4d", "--observations", "x.json"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("possible values: 1d, 2d, 3d"));
}

#[test]
fn old_and_new_spellings_give_the_same_files_and_numbers() {
    let d = tmp("spellings");
    let (new_sim, old_sim) = (d.join("new"), d.join("old"));
    let sim = ["--lrf", "2d", "--views", "6", "--seed", "3"];
    let (new_dir, old_dir) = (s(&new_sim), s(&old_sim));
    let new_args: Vec<&str> = [&["simulate"][..], &sim, &["-o", &new_dir]].concat();
    let (_, err) = ok(&new_args);
    assert!(!err.contains("deprecated"), "{err}");
    let old_args: Vec<&str> = [&["lrf", "simulate"][..], &sim, &["--out", &old_dir]].concat();
    let (_, err) = ok(&old_args);
    let notes: Vec<&str> = err.lines().filter(|l| l.contains("deprecated")).collect();
    assert_eq!(notes.len(), 1, "{err}");
    assert!(notes[0].contains("lrfcal simulate --lrf 2d|3d"), "{err}");
    for f in ["observations.json", "truth.json", "scans/0001.csv"] {
        let a = std::fs::read(new_sim.join(f)).expect("new file");
        let b = std::fs::read(old_sim.join(f)).expect("old file");
        assert!(a == b, "{f} differs between the spellings");
    }
    let obs = s(&new_sim.join("observations.json"));
    let (new_out, _) = ok(&[
        "calibrate",
        "--lrf",
        "2d",
        "--observations",
        &obs,
        "-o",
        &s(&d.join("new.json")),
    ]);
    let (old_out, err) = ok(&[
        "lrf",
        "calibrate",
        "--observations",
        &obs,
        "-o",
        &s(&d.join("old.json")),
    ]);
    assert!(err.contains("use `lrfcal calibrate --lrf 2d|3d`"), "{err}");
    let strip = |t: &str| {
        t.lines()
            .filter(|l| !l.starts_with("wrote"))
            .collect::<Vec<_>>()
            .join("\n")
    };
    assert_eq!(strip(&new_out), strip(&old_out));
    assert!(new_out.contains("laser (2d)"), "{new_out}");
    let a: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("new.json")).expect("new")).expect("json");
    let b: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("old.json")).expect("old")).expect("json");
    assert_eq!(a["laser"], b["laser"]);
    assert_eq!(a["laser"]["kind"], "2d");
    // report --lrf checks the result's kind
    let o = run(&[
        "report",
        &s(&d.join("new.json")),
        "--lrf",
        "3d",
        "-o",
        &s(&d.join("r.html")),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("is a 2d result, not --lrf 3d"));
    assert!(!d.join("r.html").exists());
    ok(&[
        "report",
        &s(&d.join("new.json")),
        "--lrf",
        "2d",
        "-o",
        &s(&d.join("r.html")),
    ]);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn study_lrf_runs_the_scanner_study_and_the_old_spelling_agrees() {
    let d = tmp("study");
    let args = ["--views", "6", "--trials", "2", "--scan-noise", "5"];
    let mut new = vec!["study", "--lrf", "2d"];
    new.extend(args);
    new.extend(["-o", "NEW"]);
    let nd = s(&d.join("n"));
    let new: Vec<&str> = new
        .into_iter()
        .map(|a| if a == "NEW" { nd.as_str() } else { a })
        .collect();
    let (out_new, _) = ok(&new);
    assert!(out_new.contains("2 trials (2 ok)"), "{out_new}");
    assert!(out_new.contains("Cramer-Rao"), "{out_new}");
    let j: serde_json::Value = serde_json::from_slice(
        &std::fs::read(d.join("n/scan-study.json")).expect("scan-study.json"),
    )
    .expect("json");
    assert_eq!(j["trials"].as_array().map(Vec::len), Some(2));
    let mut old = vec!["lrf", "study", "--lrf", "2d"];
    old.extend(args);
    let (out_old, err) = ok(&old);
    assert!(err.contains("use `lrfcal study --lrf 2d|3d`"), "{err}");
    assert_eq!(out_new, out_old);
    // a single-beam KIND with a scanner is refused, naming why
    let o = run(&["study", "noise", "--lrf", "3d"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no KIND"));
    let _ = std::fs::remove_dir_all(&d);
}
