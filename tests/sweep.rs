//! `turfsim scene sweep` (paired compressions that differ in one model parameter) and `scene
//! export` (VTK). What makes the sweep's runs paired is checked: the reference run is the
//! plain `scene compress` of the same turf bit for bit, a second call reuses the states
//! instead of recomputing, and a reference state of another turf is refused.

use std::path::Path;
use std::process::{Command, Output};

#[path = "common/ci.rs"]
mod ci;

fn turfsim(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_turfsim"))
        .current_dir(dir)
        .args(args)
        .output()
        .expect("turfsim runs")
}

fn ok(dir: &Path, args: &[&str]) -> (String, String) {
    let out = turfsim(dir, args);
    let (so, se) = (
        String::from_utf8_lossy(&out.stdout).to_string(),
        String::from_utf8_lossy(&out.stderr).to_string(),
    );
    assert!(out.status.success(), "turfsim {args:?} failed:\n{se}");
    (so, se)
}

fn small_relaxed_turf(dir: &Path, seed: &str) -> String {
    let g = format!("g{seed}.h5");
    let r = format!("r{seed}.h5");
    ok(
        dir,
        &[
            "scene",
            "generate",
            "--tubes",
            "10",
            "--seed-density",
            "50",
            "--cone-angle",
            "60",
            "--seed",
            seed,
            "--elements",
            "20",
            "--out",
            &g,
        ],
    );
    ok(
        dir,
        &[
            "scene",
            "relax",
            &g,
            "--time",
            "0.002",
            "--threads",
            "1",
            "--out",
            &r,
        ],
    );
    r
}

#[test]
fn a_sweep_pairs_runs_reuses_states_and_refuses_another_turfs_reference() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let r1 = small_relaxed_turf(dir, "3");
    let r2 = small_relaxed_turf(dir, "4");

    // The reference as a plain compression.
    ok(
        dir,
        &[
            "scene",
            "compress",
            &r1,
            "--strain",
            "0.03",
            "--threads",
            "1",
            "--out",
            "c1.h5",
        ],
    );
    let sweep = |out_dir: &str, extra: &[&str]| {
        let mut args = vec![
            "scene",
            "sweep",
            r1.as_str(),
            "--set",
            "punch_speed_um_per_us=3,6",
            "--strain",
            "0.03",
            "--out-dir",
            out_dir,
            "--jobs",
            "2",
        ];
        args.extend_from_slice(extra);
        turfsim(dir, &args)
    };
    let first = sweep("sw", &[]);
    let se = String::from_utf8_lossy(&first.stderr).to_string();
    assert!(first.status.success(), "{se}");
    let table = String::from_utf8_lossy(&first.stdout).to_string();
    assert!(
        table.contains("| punch_speed_um_per_us | runs |"),
        "{table}"
    );
    assert!(table.contains("Paired differences"), "{table}");
    let reference: Vec<_> = std::fs::read_dir(dir.join("sw"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.to_string_lossy().ends_with(".input.h5"))
        .collect();
    assert_eq!(reference.len(), 1, "one reference state per turf");
    // Only the parameter differs: the reference run is the plain compression, bit for bit.
    let m_plain = ok(dir, &["scene", "measure", "--json", "c1.h5"]).0;
    let m_ref = ok(
        dir,
        &["scene", "measure", "--json", reference[0].to_str().unwrap()],
    )
    .0;
    assert_eq!(
        m_plain, m_ref,
        "the sweep's reference run is the plain compression"
    );
    let csv = std::fs::read_to_string(dir.join("sw/sweep.csv")).unwrap();
    assert_eq!(
        csv.lines().count(),
        1 + 2,
        "a header and one row per run:\n{csv}"
    );

    // A second call reuses both states and prints the same table.
    let again = sweep("sw", &[]);
    let se2 = String::from_utf8_lossy(&again.stderr).to_string();
    assert!(again.status.success(), "{se2}");
    assert_eq!(se2.matches(": reused").count(), 2, "{se2}");
    assert_eq!(String::from_utf8_lossy(&again.stdout), table);

    // The plain compression adopted as the reference is reused, not recomputed...
    let adopted = sweep("sw2", &["--reference-states", "c1.h5"]);
    let se3 = String::from_utf8_lossy(&adopted.stderr).to_string();
    assert!(adopted.status.success(), "{se3}");
    assert_eq!(se3.matches(": reused").count(), 1, "{se3}");
    // ...but a compression of another turf is refused.
    ok(
        dir,
        &[
            "scene",
            "compress",
            &r2,
            "--strain",
            "0.03",
            "--threads",
            "1",
            "--out",
            "c2.h5",
        ],
    );
    let wrong = sweep("sw3", &["--reference-states", "c2.h5"]);
    assert!(!wrong.status.success());
    let msg = String::from_utf8_lossy(&wrong.stderr);
    assert!(msg.contains("not the input's scene"), "{msg}");
    // With a parameter held (--with), a reference made under it is adopted too (its
    // relaxed snapshot carries the held value, the input does not).
    let held = sweep("sw5", &["--with", "damping_rate_per_us=20"]);
    assert!(
        held.status.success(),
        "{}",
        String::from_utf8_lossy(&held.stderr)
    );
    let held_ref: Vec<_> = std::fs::read_dir(dir.join("sw5"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| {
            let n = p.to_string_lossy();
            n.ends_with(".h5") && !n.contains("punch_speed")
        })
        .collect();
    assert_eq!(held_ref.len(), 1, "{held_ref:?}");
    let held_ref = held_ref[0].to_str().unwrap();
    let adopted_held = sweep(
        "sw6",
        &[
            "--with",
            "damping_rate_per_us=20",
            "--reference-states",
            held_ref,
        ],
    );
    let se6 = String::from_utf8_lossy(&adopted_held.stderr).to_string();
    assert!(adopted_held.status.success(), "{se6}");
    assert_eq!(se6.matches(": reused").count(), 1, "{se6}");
    // A held key that a value leaves unread (Anderson mixing without projected passes, model
    // 6's friction) does not make that value another run: it is named, and found again, as
    // without it. Two keys varied together name their runs by both.
    let unread = turfsim(
        dir,
        &[
            "scene",
            "sweep",
            &r1,
            "--set",
            "friction_projected_passes/friction_sweeps=0/4,2/4",
            "--with",
            "friction_anderson_depth=2",
            "--strain",
            "0.03",
            "--out-dir",
            "sw7",
        ],
    );
    let se7 = String::from_utf8_lossy(&unread.stderr).to_string();
    assert!(unread.status.success(), "{se7}");
    let mut names: Vec<String> = std::fs::read_dir(dir.join("sw7"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .filter(|n| n.ends_with(".h5"))
        .map(|n| n.split_once('.').unwrap().1.to_string())
        .collect();
    names.sort();
    assert_eq!(
        names,
        [
            "friction_anderson_depth-2.friction_projected_passes-2.friction_sweeps-4.h5",
            "friction_projected_passes-0.friction_sweeps-4.h5",
        ],
        "named by what the runs read"
    );
    // The plain compression (model 7's defaults: 16 passes of one sweep) as the reference
    // of a joint value, against model 6's friction found again in the same folder: both
    // reused, nothing computed.
    let joint = turfsim(
        dir,
        &[
            "scene",
            "sweep",
            &r1,
            "--set",
            "friction_projected_passes/friction_sweeps=16/1,0/4",
            "--strain",
            "0.03",
            "--out-dir",
            "sw7",
            "--reference-states",
            "c1.h5",
        ],
    );
    let se8 = String::from_utf8_lossy(&joint.stderr).to_string();
    assert!(joint.status.success(), "{se8}");
    assert_eq!(se8.matches(": reused").count(), 2, "{se8}");
    assert!(!se8.contains(" steps/s)"), "nothing computed: {se8}");
    let table8 = String::from_utf8_lossy(&joint.stdout);
    assert!(
        table8.contains("| friction_projected_passes/friction_sweeps | runs |"),
        "{table8}"
    );
    let short = turfsim(
        dir,
        &[
            "scene",
            "sweep",
            &r1,
            "--set",
            "friction_projected_passes/friction_sweeps=0/4,2",
            "--out-dir",
            "sw9",
        ],
    );
    assert!(!short.status.success());
    let msg = String::from_utf8_lossy(&short.stderr);
    assert!(
        msg.contains("does not give one value (separated by `/`) for each of the 2 keys"),
        "{msg}"
    );
    // A bad parameter is named before any work.
    let bad = turfsim(
        dir,
        &[
            "scene",
            "sweep",
            &r1,
            "--set",
            "time_step=1e-6,2e-6",
            "--out-dir",
            "sw4",
        ],
    );
    assert!(!bad.status.success());
    let msg = String::from_utf8_lossy(&bad.stderr);
    assert!(msg.contains("unknown model parameter `time_step`"), "{msg}");
}

/// Issue 14, A.1: `scene export` writes VTK that VTK's own reader opens with the right
/// counts (python `vtk`; when it is missing the test says so, and fails under `CI=true`).
#[test]
fn vtk_export_is_read_by_vtk_with_the_right_counts() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let r = small_relaxed_turf(dir, "5");
    ok(
        dir,
        &[
            "scene",
            "compress",
            &r,
            "--strain",
            "0.02",
            "--threads",
            "1",
            "--out",
            "c.h5",
        ],
    );
    ok(
        dir,
        &["scene", "export", "c.h5", "--out", "vtk", "--samples", "4"],
    );
    let script = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/py/read_vtk.py");
    let out = match Command::new("python3")
        .arg(&script)
        .arg(dir.join("vtk"))
        .output()
    {
        Ok(o) => o,
        Err(e) => {
            let why = format!("cannot run python3: {e}");
            return ci::missing_dependency("VTK interoperability test", &why);
        }
    };
    if out.status.code() == Some(3) {
        let why = String::from_utf8_lossy(&out.stderr);
        let why = format!("{}; `bash .ci/setup` installs it", why.trim());
        return ci::missing_dependency("VTK interoperability test", &why);
    }
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let tubes = j["tubes"].as_array().unwrap();
    // generated, relaxed, strain_0.01, strain_0.02, and the final state.
    assert!(tubes.len() >= 4, "{j}");
    for t in tubes {
        // 10 tubes of 20 elements, 4 points per element plus the end.
        assert_eq!(t["points"], 10 * (20 * 4 + 1), "{t}");
        assert_eq!(t["lines"], 10, "{t}");
        let names: Vec<&str> = t["arrays"]
            .as_array()
            .unwrap()
            .iter()
            .map(|a| a.as_str().unwrap())
            .collect();
        assert_eq!(
            names,
            ["arc_length_um", "curvature_per_um", "stuck", "tube"]
        );
    }
    let last = tubes.last().unwrap();
    assert!(
        last["stuck"].as_u64().unwrap() >= 1,
        "ends on the punch at strain 0.02: {last}"
    );
    let walls = j["walls"].as_array().unwrap();
    assert_eq!(
        walls.first().unwrap()["polys"],
        1,
        "generated: the substrate only"
    );
    assert_eq!(
        walls.last().unwrap()["polys"],
        2,
        "compressed: substrate and punch"
    );
    assert_eq!(j["pvd"].as_array().unwrap().len(), tubes.len());
}
