//! Same bits whichever variant of the C math library the machine selects (model 5,
//! docs/determinism.md). glibc picks FMA or SSE2 versions of `pow`, `sin`, `cos` by the
//! CPU; `GLIBC_TUNABLES=glibc.cpu.hwcaps=-FMA,-AVX2` makes it take the SSE2 ones here, as
//! on a CPU without FMA. Under model 4 (host `powf`, `sin`, `cos`, `acos`) the first turf
//! below was generated differently that way, and the second's compression from one relaxed
//! state (its sliding contacts call the friction power every step) ran differently
//! (measured: `cmp` of the two files each time), as did a compression of a paper turf
//! (positions 31 nm apart at strain 0.01).
//!
//! The test first asks whether the tunable changes the host library's results on this
//! machine at all (a child process of this test binary prints a digest of host `powf` and
//! `sin` values); where it does not (no glibc, no FMA, another architecture), the file
//! comparison still runs but cannot fail for this reason, and the test says so.

use std::path::{Path, PathBuf};
use std::process::Command;

const TUNABLE: &str = "glibc.cpu.hwcaps=-FMA,-AVX2";

/// A digest of the host library's `powf` and `sin` over fixed inputs (the very calls model
/// 4 made), to see whether the tunable changes them.
#[allow(clippy::disallowed_methods)]
fn host_math_digest() -> u64 {
    let mut s: u64 = 0x2545_F491_4F6C_DD1D;
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for _ in 0..200_000 {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        let u = (s >> 11) as f64 / (1u64 << 53) as f64;
        let x = 1e-3 + 1e3 * u;
        for v in [x.powf(0.1), (7.0 * u).sin()] {
            h = (h ^ v.to_bits()).wrapping_mul(0x0100_0000_01b3);
        }
    }
    h
}

/// Run in a child with the tunable set: prints the digest (does nothing otherwise).
#[test]
fn host_math_probe() {
    if std::env::var_os("TURFSIM_HOST_MATH_PROBE").is_some() {
        println!("digest={}", host_math_digest());
    }
}

fn turfsim(args: &[&str], tunable: bool) {
    let mut c = Command::new(env!("CARGO_BIN_EXE_turfsim"));
    c.args(args);
    if tunable {
        c.env("GLIBC_TUNABLES", TUNABLE);
    } else {
        c.env_remove("GLIBC_TUNABLES");
    }
    let out = c.output().expect("run turfsim");
    assert!(
        out.status.success(),
        "turfsim {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Generate a turf of 16 tubes x 40 elements at rho_S = 100 /um^2 (cone angle `cone`
/// degrees, `seed`) and relax it 2000 steps into `dir`, with or without the tunable; the
/// two files' paths.
fn generate_and_relax(dir: &Path, cone: &str, seed: &str, tunable: bool) -> (PathBuf, PathBuf) {
    let (gen_path, relax_path) = (dir.join("gen.h5"), dir.join("relax.h5"));
    let (g, r) = (gen_path.to_str().unwrap(), relax_path.to_str().unwrap());
    turfsim(
        &[
            "scene",
            "generate",
            "--tubes",
            "16",
            "--elements",
            "40",
            "--seed-density",
            "100",
            "--cone-angle",
            cone,
            "--seed",
            seed,
            "--out",
            g,
        ],
        tunable,
    );
    turfsim(
        &[
            "scene",
            "relax",
            g,
            "--time",
            "0.004",
            "--threads",
            "1",
            "--out",
            r,
        ],
        tunable,
    );
    (gen_path, relax_path)
}

/// Say whether the tunable changes the host library's `powf` and `sin` here (whether the
/// comparisons can fail on this machine).
fn report_whether_the_tunable_changes_the_host_library() {
    let child = Command::new(std::env::current_exe().unwrap())
        .args([
            "host_math_probe",
            "--exact",
            "--nocapture",
            "--test-threads=1",
        ])
        .env("TURFSIM_HOST_MATH_PROBE", "1")
        .env("GLIBC_TUNABLES", TUNABLE)
        .output()
        .expect("run the probe");
    assert!(child.status.success(), "the probe failed");
    let text = String::from_utf8_lossy(&child.stdout);
    // libtest may print the test's name on the same line, before its output.
    let theirs: Option<u64> = text.split_once("digest=").and_then(|(_, rest)| {
        let digits: String = rest.chars().take_while(char::is_ascii_digit).collect();
        digits.parse().ok()
    });
    let varies = theirs.expect("the probe printed its digest") != host_math_digest();
    eprintln!(
        "the host's pow and sin {} under {TUNABLE}",
        if varies {
            "differ (the comparison can fail)"
        } else {
            "do not differ on this machine (the comparison cannot fail for it)"
        }
    );
}

#[test]
fn turfs_and_trajectories_do_not_depend_on_the_hosts_math_library() {
    report_whether_the_tunable_changes_the_host_library();
    let base = tempfile::tempdir().unwrap();
    let (a, b) = (base.path().join("host"), base.path().join("tunable"));
    std::fs::create_dir_all(&a).unwrap();
    std::fs::create_dir_all(&b).unwrap();
    // Seed 5 at 45 deg: a turf model 4 generated differently under the tunable.
    let (gen_a, relax_a) = generate_and_relax(&a, "45", "5", false);
    let (gen_b, relax_b) = generate_and_relax(&b, "45", "5", true);
    let read = |p: PathBuf| std::fs::read(p).unwrap();
    assert!(
        read(gen_a) == read(gen_b),
        "the generated turf depends on the host's math library"
    );
    assert!(
        read(relax_a) == read(relax_b),
        "the relaxation depends on the host's math library"
    );
}

/// The friction power's path: one relaxed state of a straight turf (alpha = 22.5 deg, whose
/// compression slides many contacts) compressed to strain 0.01 with and without the
/// tunable.
#[test]
fn a_compression_with_sliding_contacts_does_not_depend_on_the_hosts_math_library() {
    report_whether_the_tunable_changes_the_host_library();
    let dir = tempfile::tempdir().unwrap();
    let (_, relax) = generate_and_relax(dir.path(), "22.5", "1", false);
    let r = relax.to_str().unwrap();
    let p = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    let mut out = Vec::new();
    for (tunable, name) in [(false, "host.h5"), (true, "tunable.h5")] {
        let c = p(name);
        turfsim(
            &[
                "scene",
                "compress",
                r,
                "--strain",
                "0.01",
                "--threads",
                "1",
                "--out",
                &c,
            ],
            tunable,
        );
        out.push(std::fs::read(c).unwrap());
    }
    assert!(
        out[0] == out[1],
        "the compression depends on the host's math library"
    );
}
