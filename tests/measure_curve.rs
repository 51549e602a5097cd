//! `turfsim scene measure --curve FILE.csv`: a stress-strain curve from any source is
//! measured exactly as turfsim measures its own runs.

use std::path::Path;
use std::process::Command;

use serde_json::Value;

fn turfsim(dir: &Path, args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_turfsim"))
        .current_dir(dir)
        .args(args)
        .output()
        .expect("turfsim runs")
}

fn ok(dir: &Path, args: &[&str]) -> String {
    let out = turfsim(dir, args);
    assert!(
        out.status.success(),
        "turfsim {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

fn json(dir: &Path, args: &[&str]) -> Value {
    serde_json::from_str(&ok(dir, args)).unwrap()
}

/// The fields of the stress-strain estimators (not the turf's).
const RESPONSE: [&str; 12] = [
    "modulus_mpa",
    "modulus_strains",
    "modulus_windows",
    "modulus_steepest_window_mpa",
    "modulus_fraction_mpa",
    "modulus_fixed_window_mpa",
    "modulus_secant_mpa",
    "peak_stress_mpa",
    "peak_strain",
    "peak_dropped",
    "load_drop",
    "sigma_b_mpa",
];

#[test]
fn a_synthetic_curve_in_pa_or_mpa_gives_its_known_values() {
    let dir = tempfile::tempdir().unwrap();
    // Linear at 40 MPa to a peak at strain 0.04, a fall to 60 % by 0.05, a plateau; a
    // column the reader must ignore, and the columns in another order.
    let f = |e: f64| {
        if e <= 0.04 {
            40e6 * e
        } else if e <= 0.05 {
            1.6e6 * (1.0 - 40.0 * (e - 0.04))
        } else {
            0.96e6
        }
    };
    let (mut pa, mut mpa) = (
        String::from("time_us,stress_Pa,strain\n"),
        String::from("strain,stress_MPa\n"),
    );
    for i in 0..=240 {
        let e = i as f64 * 0.0005;
        pa.push_str(&format!("{},{:?},{:?}\n", i, f(e), e));
        mpa.push_str(&format!("{:?},{:?}\n", e, f(e) * 1e-6));
    }
    std::fs::write(dir.path().join("pa.csv"), pa).unwrap();
    std::fs::write(dir.path().join("mpa.csv"), mpa).unwrap();
    let a = json(
        dir.path(),
        &["scene", "measure", "--curve", "pa.csv", "--json"],
    );
    let b = json(
        dir.path(),
        &["scene", "measure", "--curve", "mpa.csv", "--json"],
    );
    let num = |v: &Value, k: &str| v[k].as_f64().unwrap_or(f64::NAN);
    assert!((num(&a, "modulus_mpa") - 40.0).abs() < 1e-6, "{a}");
    assert!((num(&a, "peak_strain") - 0.04).abs() < 0.002, "{a}");
    assert!((num(&a, "sigma_b_mpa") - 0.96).abs() < 1e-9, "{a}");
    assert_eq!(a["peak_dropped"], Value::Bool(true));
    assert_eq!(a["flags"], Value::Array(Vec::new()), "{a}");
    // What needs a turf is absent, not invented.
    assert!(
        a["balance"].is_null() && a["wavelength_um"].is_null(),
        "{a}"
    );
    assert_eq!(a["wavelength_tubes"], Value::from(0));
    for k in RESPONSE {
        // MPa scaled back to Pa differs from the Pa column by rounding only.
        let (x, y) = (&a[k], &b[k]);
        match (x.as_f64(), y.as_f64()) {
            (Some(x), Some(y)) => assert!((x - y).abs() <= 1e-9 * x.abs().max(1.0), "{k}"),
            _ if x.is_array() => {}
            _ => assert_eq!(x, y, "{k}"),
        }
    }
    // The text output says what it measured.
    let text = ok(dir.path(), &["scene", "measure", "--curve", "pa.csv"]);
    assert!(
        text.contains("initial modulus E       40.000 MPa"),
        "{text}"
    );
    assert!(text.contains("a curve without a turf"), "{text}");
}

#[test]
fn a_runs_own_series_as_a_csv_is_measured_as_the_run_is() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    ok(
        d,
        &[
            "scene",
            "generate",
            "--tubes",
            "8",
            "--seed-density",
            "50",
            "--cone-angle",
            "60",
            "--elements",
            "16",
            "--out",
            "g.h5",
        ],
    );
    ok(
        d,
        &[
            "scene",
            "relax",
            "g.h5",
            "--time",
            "0.002",
            "--threads",
            "1",
            "--out",
            "r.h5",
        ],
    );
    ok(
        d,
        &[
            "scene",
            "compress",
            "r.h5",
            "--strain",
            "0.03",
            "--threads",
            "1",
            "--out",
            "c.h5",
        ],
    );
    let st = turfsim::io::read_state(&d.join("c.h5")).unwrap();
    let mut csv = String::from("strain,stress_Pa\n");
    for s in &st.series {
        csv.push_str(&format!("{:?},{:?}\n", s.strain_mean, s.stress_mean));
    }
    std::fs::write(d.join("curve.csv"), csv).unwrap();
    let run = json(d, &["scene", "measure", "c.h5", "--json"]);
    let curve = json(d, &["scene", "measure", "--curve", "curve.csv", "--json"]);
    for k in RESPONSE {
        assert_eq!(run[k], curve[k], "{k}");
    }
    // The flags of the estimators are the same too.
    assert_eq!(run["flags"], curve["flags"]);
}

#[test]
fn a_bad_curve_file_is_refused_with_the_line_and_the_cause() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let cases = [
        (
            "nohead.csv",
            "0.001,1000\n0.002,2000\n",
            "no column `strain`",
        ),
        (
            "nostress.csv",
            "strain,force_pN\n0.001,1000\n",
            "no column `stress_Pa`",
        ),
        (
            "text.csv",
            "strain,stress_Pa\n0.001,1000\n0.002,lots\n",
            "line 3: stress `lots` is not a number",
        ),
        (
            "unsorted.csv",
            "strain,stress_Pa\n0.002,1000\n0.001,2000\n",
            "line 3: strain 0.001 is below the previous line's 0.002",
        ),
        (
            "short.csv",
            "strain,stress_Pa\n0.001,1000\n0.002,2000\n",
            "fewer than 4 samples",
        ),
    ];
    for (name, text, needle) in cases {
        std::fs::write(d.join(name), text).unwrap();
        let out = turfsim(d, &["scene", "measure", "--curve", name]);
        assert!(!out.status.success(), "{name} accepted");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle) && err.contains(name), "{name}: {err}");
    }
    // A state and a curve at once is refused by the parser.
    std::fs::write(d.join("c.csv"), "strain,stress_Pa\n").unwrap();
    let out = turfsim(d, &["scene", "measure", "x.h5", "--curve", "c.csv"]);
    assert!(!out.status.success());
}
