//! What a first run prints on stderr (issue #19): no carriage returns into a pipe or a file,
//! plain progress lines only with `--progress`, nothing routine with `--quiet`.

use std::path::Path;
use std::process::{Command, Output};

fn lrfcal(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_lrfcal"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("run lrfcal")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn progress_is_silent_in_a_pipe_plain_with_progress_and_gone_with_quiet() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let dir = tmp.path();
    let sim = lrfcal(dir, &["simulate", "--render", "--views", "4", "-o", "ds"]);
    assert!(sim.status.success(), "simulate: {}", stderr(&sim));

    // Default: stderr is a pipe here, so indicatif draws nothing: no progress, no '\r'.
    let plain = lrfcal(dir, &["detect", "ds", "-o", "a.json"]);
    assert!(plain.status.success(), "{}", stderr(&plain));
    let e = stderr(&plain);
    assert!(!e.contains('\r'), "carriage return in a pipe: {e:?}");
    assert!(!e.contains("detect: "), "progress in a pipe: {e:?}");

    // --progress: one plain line per image (4 <= 20), the last one "4/4", still no '\r'.
    let prog = lrfcal(dir, &["--progress", "detect", "ds", "-o", "b.json"]);
    assert!(prog.status.success(), "{}", stderr(&prog));
    let e = stderr(&prog);
    assert!(!e.contains('\r'), "{e:?}");
    let lines: Vec<&str> = e.lines().filter(|l| l.starts_with("detect: ")).collect();
    assert_eq!(lines.last().copied(), Some("detect: 4/4"), "{e}");
    assert!(!lines.is_empty() && lines.len() <= 4, "{lines:?}");

    // --quiet (also after the subcommand, the flags are global): no progress, no notes.
    let q = lrfcal(
        dir,
        &["detect", "ds", "-o", "c.json", "--quiet", "--progress"],
    );
    assert!(q.status.success(), "{}", stderr(&q));
    let e = stderr(&q);
    assert!(!e.contains("detect: ") && !e.contains("note:"), "{e:?}");

    // The observations do not depend on what is printed.
    let a = std::fs::read(dir.join("a.json")).expect("a.json");
    assert_eq!(a, std::fs::read(dir.join("b.json")).expect("b.json"));
    assert_eq!(a, std::fs::read(dir.join("c.json")).expect("c.json"));
}

#[test]
fn quiet_and_verbose_cannot_be_given_together() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let o = lrfcal(tmp.path(), &["--quiet", "--verbose", "demo"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("cannot be used with"), "{}", stderr(&o));
}

#[test]
fn the_demo_raises_no_warning_about_its_own_data() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let o = lrfcal(tmp.path(), &["demo"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(e.trim().is_empty(), "the demo warned about itself: {e}");
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("detected the board in 12 of 12"), "{out}");
}

/// The bootstrap reports its progress like detection (issue #19): plain lines with
/// `--progress`, at most 20, the last one "bootstrap: N/N"; nothing in a pipe without it.
#[test]
fn bootstrap_progress_is_plain_with_progress_and_silent_in_a_pipe() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let dir = tmp.path();
    let sim = lrfcal(
        dir,
        &["simulate", "--views", "8", "--seed", "3", "-o", "sim"],
    );
    assert!(sim.status.success(), "simulate: {}", stderr(&sim));
    let args = [
        "calibrate",
        "--observations",
        "sim/observations.json",
        "--bootstrap",
        "30",
    ];
    let prog = lrfcal(dir, &[&["--progress"], &args[..]].concat());
    assert!(prog.status.success(), "{}", stderr(&prog));
    let e = stderr(&prog);
    let lines: Vec<&str> = e.lines().filter(|l| l.starts_with("bootstrap: ")).collect();
    assert_eq!(lines.last().copied(), Some("bootstrap: 30/30"), "{e}");
    assert!(lines.len() <= 20 && !e.contains('\r'), "{lines:?}");
    let plain = lrfcal(dir, &args);
    assert!(plain.status.success(), "{}", stderr(&plain));
    assert!(
        !stderr(&plain).contains("bootstrap: "),
        "{}",
        stderr(&plain)
    );
}

/// The robust and scanner studies show progress like every other long loop: plain lines with
/// `--progress` ending at n/n, nothing in a pipe without it.
#[test]
fn robust_and_scanner_study_progress() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let dir = tmp.path();
    for (args, what) in [
        (
            &[
                "study", "robust", "--rig", "table2", "--trials", "4", "--views", "6",
            ][..],
            "study robust: ",
        ),
        (
            &["study", "--lrf", "2d", "--trials", "3", "--views", "6"][..],
            "scanner study: ",
        ),
    ] {
        let prog = lrfcal(dir, &[&["--progress"], args].concat());
        assert!(prog.status.success(), "{}", stderr(&prog));
        let e = stderr(&prog);
        let lines: Vec<&str> = e.lines().filter(|l| l.starts_with(what)).collect();
        let n = args[args.iter().position(|a| *a == "--trials").expect("trials") + 1];
        assert_eq!(
            lines.last().copied(),
            Some(format!("{what}{n}/{n}").as_str()),
            "{e}"
        );
        let quiet = lrfcal(dir, args);
        assert!(quiet.status.success(), "{}", stderr(&quiet));
        assert!(!stderr(&quiet).contains(what), "{}", stderr(&quiet));
    }
}
