//! The command line's own outputs: shell completions and manual pages from the clap
//! definitions (so they cannot drift from the options).

use std::process::Command;

fn turfsim(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_turfsim"))
        .args(args)
        .output()
        .expect("turfsim runs")
}

#[test]
fn completions_know_the_subcommands_and_their_options() {
    for shell in ["bash", "zsh", "fish"] {
        let out = turfsim(&["completions", shell]);
        assert!(out.status.success(), "{shell}");
        let text = String::from_utf8_lossy(&out.stdout);
        for word in ["campaign", "sweep", "reference-states", "lease-secs"] {
            assert!(text.contains(word), "{shell} completions lack {word}");
        }
    }
    let out = turfsim(&["completions", "tcsh-and-more"]);
    assert!(!out.status.success(), "an unknown shell is refused");
}

#[test]
fn man_pages_cover_every_subcommand() {
    let dir = tempfile::tempdir().unwrap();
    let out = turfsim(&["man", "--out", dir.path().to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for page in [
        "turfsim.1",
        "turfsim-campaign-run.1",
        "turfsim-scene-sweep.1",
        "turfsim-bench.1",
    ] {
        let text = std::fs::read_to_string(dir.path().join(page))
            .unwrap_or_else(|e| panic!("{page}: {e}"));
        assert!(
            text.starts_with(".ie") || text.contains(".TH"),
            "{page} is roff"
        );
    }
    let sweep = std::fs::read_to_string(dir.path().join("turfsim-scene-sweep.1")).unwrap();
    assert!(
        sweep.contains("reference"),
        "options are documented on the page"
    );
    let top = turfsim(&["man"]);
    assert!(String::from_utf8_lossy(&top.stdout).contains(".TH"));
}

/// Issue 13, item 15: an error's cause is printed once (it was printed twice: "No such
/// file or directory (os error 2): No such file or directory (os error 2)", "database disk
/// image is malformed: database disk image is malformed").
#[test]
fn an_errors_cause_is_printed_once() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("absent.toml");
    let absent_h5 = dir.path().join("absent.h5");
    let garbage = dir.path().join("ledger.sqlite");
    std::fs::write(&garbage, vec![0x5a_u8; 8192]).unwrap();
    let cases: [(Vec<&str>, &str); 3] = [
        (
            vec!["campaign", "plan", missing.to_str().unwrap()],
            "No such file or directory",
        ),
        (
            vec!["scene", "stats", absent_h5.to_str().unwrap()],
            "No such file or directory",
        ),
        (
            vec!["campaign", "status", "--db", garbage.to_str().unwrap()],
            "not a database",
        ),
    ];
    for (args, cause) in cases {
        let out = turfsim(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?}");
        assert_eq!(err.matches(cause).count(), 1, "{args:?}: {err}");
    }
}

/// `scene relax --set KEY=VALUE` relaxes under the changed parameter and writes it into the
/// output's scene; an unknown key or a value of the wrong kind is refused before any step.
/// `scene compress --set` likewise.
#[test]
fn scene_relax_set_overrides_a_model_parameter() {
    let dir = tempfile::tempdir().unwrap();
    let p = |n: &str| dir.path().join(n).to_str().unwrap().to_string();
    let g = turfsim(&[
        "scene",
        "generate",
        "--tubes",
        "4",
        "--seed-density",
        "50",
        "--cone-angle",
        "60",
        "--elements",
        "8",
        "--out",
        &p("g.h5"),
    ]);
    assert!(g.status.success(), "{}", String::from_utf8_lossy(&g.stderr));
    let r = turfsim(&[
        "scene",
        "relax",
        &p("g.h5"),
        "--time",
        "0.001",
        "--threads",
        "1",
        "--set",
        "constraint_tol=1e-8",
        "--out",
        &p("r.h5"),
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let input = turfsim::io::read_scene(std::path::Path::new(&p("g.h5"))).unwrap();
    let out = turfsim::io::read_scene(std::path::Path::new(&p("r.h5"))).unwrap();
    assert_eq!(input.params.constraint_tol, 1e-10);
    assert_eq!(out.params.constraint_tol, 1e-8);
    for bad in ["no_such_key=1", "constraint_tol=abc", "constraint_tol"] {
        let e = turfsim(&[
            "scene",
            "relax",
            &p("g.h5"),
            "--time",
            "0.001",
            "--set",
            bad,
            "--out",
            &p("x.h5"),
        ]);
        assert!(!e.status.success(), "{bad}");
        assert!(
            String::from_utf8_lossy(&e.stderr).contains("--set"),
            "{bad}"
        );
        assert!(!dir.path().join("x.h5").exists(), "{bad}");
    }
    // `scene compress --set` the same way: model 6's friction on the relaxed state, which
    // the output's scene carries; a bad key is refused before any step.
    let c = turfsim(&[
        "scene",
        "compress",
        &p("r.h5"),
        "--strain",
        "0.002",
        "--threads",
        "1",
        "--set",
        "friction_projected_passes=0",
        "--set",
        "friction_sweeps=4",
        "--out",
        &p("c.h5"),
    ]);
    assert!(c.status.success(), "{}", String::from_utf8_lossy(&c.stderr));
    let st = turfsim::io::read_state(std::path::Path::new(&p("c.h5"))).unwrap();
    assert_eq!(out.params.friction_projected_passes, 16);
    assert_eq!(st.scene.params.friction_projected_passes, 0);
    assert_eq!(st.scene.params.friction_sweeps, 4);
    assert_eq!(
        st.scene.params.constraint_tol, 1e-8,
        "the relaxed state's own value"
    );
    let e = turfsim(&[
        "scene",
        "compress",
        &p("r.h5"),
        "--set",
        "no_such_key=1",
        "--out",
        &p("x.h5"),
    ]);
    assert!(!e.status.success());
    assert!(String::from_utf8_lossy(&e.stderr).contains("--set"));
    assert!(!dir.path().join("x.h5").exists());
}
