//! Tests of the storage layer (`turfsim::io`): bit-exact round trips, atomic writes,
//! damaged and foreign files, determinism of the file bytes, h5py interoperability and
//! speed.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use hdf5_metno as hdf5;
use turfsim::io::{
    self, IoError, file_blake3, read_scene, read_state, scene_content_hash, state_content_hash,
    write_scene, write_scene_atomic, write_state, write_state_atomic,
};
use turfsim::model::{Diagnostics, EndBc, Generation, ModelParams, Punch, Scene, Tube, Vec3};
use turfsim::sim::{Sample, StageKind, StageState};

#[path = "common/ci.rs"]
mod ci;

/// Deterministic pseudo-random numbers (splitmix64), so fixtures have no structure a
/// transposition or an off-by-one could hide behind.
struct Rng(u64);

impl Rng {
    fn u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    fn f64(&mut self) -> f64 {
        (self.u64() >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }

    fn v3(&mut self) -> Vec3 {
        Vec3::new(self.f64(), self.f64(), self.f64())
    }
}

fn tube(rng: &mut Rng, n_elem: usize, base: EndBc, top: EndBc) -> Tube {
    let mut t = Tube::straight(
        rng.v3(),
        Vec3::new(0.1, -0.2, 1.0),
        n_elem,
        0.05 + rng.f64().abs(),
    );
    for x in t.q.iter_mut().chain(t.v.iter_mut()) {
        *x += rng.v3() * 1e-3;
    }
    for l in &mut t.lambda {
        *l = rng.f64() * 100.0;
    }
    t.base = base;
    t.top = top;
    t
}

fn scene(seed: u64, lengths: &[usize], punch: bool) -> Scene {
    let mut rng = Rng(seed);
    let bcs = [
        (EndBc::Clamped, EndBc::Free),
        (EndBc::Clamped, EndBc::Held),
        (EndBc::Free, EndBc::Clamped),
        (EndBc::Held, EndBc::Free),
    ];
    let params = ModelParams {
        friction_mu: 0.3 + rng.f64() * 0.1,
        damping_rate_per_us: 1.0 / 3.0,
        ..ModelParams::default()
    };
    Scene {
        params,
        cell: [5.0 + rng.f64(), 4.0 + rng.f64()],
        tubes: lengths
            .iter()
            .enumerate()
            .map(|(i, &n)| tube(&mut rng, n, bcs[i % 4].0, bcs[i % 4].1))
            .collect(),
        time: 0.123_456_789,
        step: 61_728,
        punch: punch.then(|| Punch {
            z: 12.5 + rng.f64(),
            speed: 3.0,
            z_first_contact: Some(11.75 + rng.f64()),
        }),
        generation: Generation {
            seed_density_per_um2: 50.0,
            cone_angle_rad: 0.3,
            walk_step_um: 1.0,
            seed: u64::MAX - 12_345, // above i64::MAX on purpose
        },
        diagnostics: Diagnostics {
            lj_capped: 17,
            degenerate_contacts: 3,
            punch_attachments: 9,
            punch_detachments: u64::MAX - 4,
        },
        // Model 6's friction memory, sorted by (node, seg), every bit exercised.
        friction: (0..5)
            .map(|k| turfsim::model::FrictionMemory {
                node: 3 * k,
                seg: 40 + k,
                force: [rng.f64() - 0.5, -1e4 * rng.f64(), 1e-300],
                ratio: rng.f64(),
            })
            .collect(),
    }
}

fn state(seed: u64, lengths: &[usize], n_samples: usize) -> StageState {
    let mut rng = Rng(seed ^ 0xabcd);
    let mut snap = scene(seed + 1, &[2, 5], false);
    snap.punch = Some(Punch {
        z: 3.0,
        speed: 3.0,
        z_first_contact: None,
    });
    StageState {
        kind: StageKind::Compress,
        scene: scene(seed, lengths, true),
        stage_step: 1234,
        stage_steps_total: 100_000,
        series: (0..n_samples)
            .map(|i| Sample {
                time: i as f64 * 1e-3,
                bending_energy: rng.f64(),
                lj_energy: rng.f64(),
                kinetic_energy: rng.f64(),
                punch_z: 10.0 - i as f64 * 0.01,
                punch_force: rng.f64() * 1e3,
                strain: i as f64 * 1e-3,
                stress: rng.f64() * 1e5,
                constraint_residual: rng.f64().abs() * 1e-12,
                support_force: rng.f64() * 1e3,
                bending_energy_mean: rng.f64(),
                lj_energy_mean: rng.f64(),
                kinetic_energy_mean: rng.f64(),
                punch_force_mean: rng.f64() * 1e3,
                support_force_mean: rng.f64() * 1e3,
                strain_mean: i as f64 * 1e-3,
                stress_mean: rng.f64() * 1e5,
                stuck_ends: i as f64,
                punch_attachments: 2.0 * i as f64,
                punch_detachments: i as f64,
            })
            .collect(),
        interval: turfsim::sim::IntervalSums {
            steps: 17,
            bending_energy: rng.f64(),
            lj_energy: rng.f64(),
            kinetic_energy: rng.f64(),
            punch_force: rng.f64(),
            support_force: rng.f64(),
            strain: rng.f64(),
            max_residual: 3.5e-11,
        },
        snapshots: vec![
            ("strain 0.05".to_owned(), snap),
            (
                "strain 0.10 / é".to_owned(),
                scene(seed + 2, &[1, 3, 4], true),
            ),
        ],
        done: false,
    }
}

fn tmpdir() -> tempfile::TempDir {
    tempfile::tempdir().expect("temporary directory")
}

#[test]
fn scene_round_trip_is_exact() {
    let dir = tmpdir();
    for (i, punch) in [true, false].into_iter().enumerate() {
        let s = scene(7 + i as u64, &[1, 4, 9, 2, 7], punch);
        let p = dir.path().join(format!("scene{i}.h5"));
        write_scene(&p, &s).unwrap();
        let r = read_scene(&p).unwrap();
        assert_eq!(r, s);
        assert_eq!(scene_content_hash(&r), scene_content_hash(&s));
        assert_eq!(r.punch.is_some(), punch);
    }
}

#[test]
fn empty_scene_round_trip() {
    let dir = tmpdir();
    let mut s = scene(1, &[], false);
    s.tubes.clear();
    let p = dir.path().join("empty.h5");
    write_scene(&p, &s).unwrap();
    assert_eq!(read_scene(&p).unwrap(), s);
    let mut st = state(1, &[], 0);
    st.snapshots.clear();
    let p = dir.path().join("empty_state.h5");
    write_state(&p, &st).unwrap();
    assert_eq!(read_state(&p).unwrap(), st);
}

#[test]
fn state_round_trip_is_exact() {
    let dir = tmpdir();
    let s = state(11, &[3, 1, 8, 5], 25);
    let p = dir.path().join("state.h5");
    write_state(&p, &s).unwrap();
    let r = read_state(&p).unwrap();
    assert_eq!(r, s);
    assert_eq!(state_content_hash(&r), state_content_hash(&s));
    assert_eq!(r.snapshots[1].0, "strain 0.10 / é");
    assert_eq!(r.snapshots[0].1.punch.unwrap().z_first_contact, None);
    // A state file also reads as its scene.
    assert_eq!(read_scene(&p).unwrap(), s.scene);
}

/// NaN (with payload and sign), -0.0, infinities and subnormals survive bit for bit.
#[test]
fn special_floats_round_trip_bit_exact() {
    let dir = tmpdir();
    let mut s = state(5, &[2, 3], 4);
    let payload_nan = f64::from_bits(0x7ff8_0000_dead_beef);
    let neg_nan = f64::from_bits(0xfff0_0000_0000_0001); // signalling, negative
    s.scene.tubes[1].v[3][2] = payload_nan;
    s.scene.tubes[0].q[0][0] = -0.0;
    s.scene.tubes[0].lambda[1] = f64::INFINITY;
    s.scene.tubes[1].lambda[0] = f64::from_bits(1); // smallest subnormal
    s.scene.params.friction_beta = neg_nan;
    s.scene.time = f64::NEG_INFINITY;
    s.series[2].punch_z = f64::NAN;
    s.snapshots[0].1.cell[1] = payload_nan;
    let p = dir.path().join("nan.h5");
    write_state(&p, &s).unwrap();
    let r = read_state(&p).unwrap();
    assert_eq!(state_content_hash(&r), state_content_hash(&s));
    let bits = |x: f64| x.to_bits();
    assert_eq!(bits(r.scene.tubes[1].v[3][2]), bits(payload_nan));
    assert_eq!(bits(r.scene.tubes[0].q[0][0]), bits(-0.0));
    assert_eq!(bits(r.scene.params.friction_beta), bits(neg_nan));
    assert_eq!(bits(r.scene.tubes[1].lambda[0]), 1);
    assert_eq!(bits(r.series[2].punch_z), bits(f64::NAN));
    assert_eq!(bits(r.snapshots[0].1.cell[1]), bits(payload_nan));
}

#[test]
fn atomic_write_leaves_no_tmp_and_returns_the_file_hash() {
    let dir = tmpdir();
    let p = dir.path().join("ck.h5");
    let s1 = state(3, &[4, 6], 10);
    let h1 = write_state_atomic(&p, &s1).unwrap();
    assert_eq!(names(dir.path()), ["ck.h5"], "temporary left behind");
    assert_eq!(h1, file_blake3(&p).unwrap());
    assert_eq!(read_state(&p).unwrap(), s1);
    // Replacing an existing checkpoint.
    let mut s2 = s1.clone();
    s2.stage_step += 1;
    let h2 = write_state_atomic(&p, &s2).unwrap();
    assert_ne!(h1, h2);
    assert_eq!(h2, file_blake3(&p).unwrap());
    assert_eq!(read_state(&p).unwrap(), s2);
    let sp = dir.path().join("scene.h5");
    let hs = write_scene_atomic(&sp, &s2.scene).unwrap();
    assert_eq!(hs, file_blake3(&sp).unwrap());
    assert_eq!(names(dir.path()), ["ck.h5", "scene.h5"]);
}

/// The files in `dir`, sorted.
fn names(dir: &Path) -> Vec<String> {
    let mut names: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    names.sort();
    names
}

#[test]
fn failed_atomic_write_keeps_the_old_file() {
    let dir = tmpdir();
    let p = dir.path().join("ck.h5");
    let s = state(3, &[2], 2);
    let h = write_state_atomic(&p, &s).unwrap();
    let mut bad = s.clone();
    bad.scene.tubes[0].v.pop(); // inconsistent: refused before anything is renamed
    let e = write_state_atomic(&p, &bad).unwrap_err();
    assert!(matches!(e, IoError::Invalid { .. }), "{e}");
    assert!(e.to_string().contains("tube 0"), "{e}");
    assert_eq!(names(dir.path()), ["ck.h5"], "temporary left behind");
    assert_eq!(file_blake3(&p).unwrap(), h);
}

/// Same content written twice (more than a second apart, so object timestamps would
/// differ if HDF5 recorded them) gives the same bytes.
#[test]
fn file_bytes_are_deterministic() {
    let dir = tmpdir();
    let s = state(21, &[3, 2, 6], 8);
    let (a, b) = (dir.path().join("a.h5"), dir.path().join("sub_b.h5"));
    let ha = write_state_atomic(&a, &s).unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1100));
    let hb = write_state_atomic(&b, &s.clone()).unwrap();
    assert_eq!(ha, hb, "file bytes differ for identical content");
    let mut s2 = s.clone();
    s2.scene.tubes[2].lambda[3] = f64::from_bits(s2.scene.tubes[2].lambda[3].to_bits() ^ 1);
    assert_ne!(ha, write_state_atomic(&b, &s2).unwrap());
}

fn assert_names_file(e: &IoError, p: &Path) {
    let msg = e.to_string();
    assert!(
        msg.contains(&p.display().to_string()),
        "message does not name the file: {msg}"
    );
}

#[test]
fn truncated_file_is_an_error() {
    let dir = tmpdir();
    let good = dir.path().join("good.h5");
    let s = state(4, &[5, 3], 6);
    write_state(&good, &s).unwrap();
    let bytes = std::fs::read(&good).unwrap();
    let p = dir.path().join("cut.h5");
    let n = bytes.len();
    for keep in [0, 7, 100, 1000, n / 3, n / 2, n - 1000, n - 9, n - 1] {
        std::fs::write(&p, &bytes[..keep]).unwrap();
        let e = read_state(&p).expect_err(&format!("truncated to {keep} of {n} bytes accepted"));
        assert_names_file(&e, &p);
        assert!(read_scene(&p).is_err());
    }
}

/// Flip one bit at many places: every read either fails or returns exactly the original
/// content (a flip in bytes nothing reads, e.g. padding); never a different state.
#[test]
fn bit_flipped_file_is_an_error_or_unchanged() {
    let dir = tmpdir();
    let good = dir.path().join("good.h5");
    let s = state(9, &[3, 2], 3);
    let h = state_content_hash(&s);
    write_state(&good, &s).unwrap();
    let bytes = std::fs::read(&good).unwrap();
    let p = dir.path().join("flipped.h5");
    let mut errors = 0;
    let stride = (bytes.len() / 150).max(1);
    let mut positions: Vec<usize> = (0..bytes.len()).step_by(stride).collect();
    // And the exact bytes of one stored number (raw data has no HDF5 checksum).
    let needle = s.scene.tubes[1].lambda[2].to_le_bytes();
    let at = bytes
        .windows(8)
        .position(|w| w == needle)
        .expect("lambda value in file");
    positions.push(at + 3);
    for &i in &positions {
        let mut b = bytes.clone();
        b[i] ^= 0x10;
        std::fs::write(&p, &b).unwrap();
        match read_state(&p) {
            Ok(r) => assert_eq!(
                state_content_hash(&r),
                h,
                "flip at byte {i} gave a different state"
            ),
            Err(e) => {
                assert_names_file(&e, &p);
                errors += 1;
            }
        }
    }
    std::fs::write(&p, {
        let mut b = bytes.clone();
        b[at + 3] ^= 0x10;
        b
    })
    .unwrap();
    let e = read_state(&p).unwrap_err();
    assert!(matches!(e, IoError::HashMismatch { .. }), "{e}");
    eprintln!(
        "bit flips: {errors} of {} detected, the rest read back unchanged",
        positions.len()
    );
    assert!(
        errors > positions.len() / 4,
        "only {errors} of {} flips detected",
        positions.len()
    );
}

/// Rewrite one root attribute of an existing file with h5 calls (as another tool would).
fn set_root_attr<T: hdf5::H5Type>(p: &Path, name: &str, value: T) {
    let f = hdf5::File::open_rw(p).unwrap();
    f.delete_attr(name).unwrap();
    f.new_attr::<T>()
        .create(name)
        .unwrap()
        .write_scalar(&value)
        .unwrap();
    f.close().unwrap();
}

#[test]
fn foreign_or_newer_files_are_refused_clearly() {
    let dir = tmpdir();
    let s = scene(2, &[2, 3], true);

    let p = dir.path().join("newer.h5");
    write_scene(&p, &s).unwrap();
    let newer = io::FORMAT_VERSION + 1;
    set_root_attr(&p, "format_version", newer);
    let msg = read_scene(&p).unwrap_err().to_string();
    for part in [
        format!("format_version {newer}").as_str(),
        format!("version {}", io::FORMAT_VERSION).as_str(),
        "newer",
        "turfsim-scene",
        "newer.h5",
    ] {
        assert!(msg.contains(part), "{msg:?} lacks {part:?}");
    }
    // A file of an older layout (checkpoints of an earlier model version) says so.
    set_root_attr(&p, "format_version", io::FORMAT_VERSION - 1);
    let msg = read_scene(&p).unwrap_err().to_string();
    assert!(
        msg.contains("older") && !msg.contains("newer turfsim"),
        "{msg}"
    );

    let p = dir.path().join("other.h5");
    write_scene(&p, &s).unwrap();
    set_root_attr(
        &p,
        "format",
        "netcdf-thing"
            .parse::<hdf5::types::VarLenUnicode>()
            .unwrap(),
    );
    let e = read_scene(&p).unwrap_err();
    assert!(matches!(e, IoError::WrongFormat { .. }), "{e}");
    let msg = e.to_string();
    assert!(
        msg.contains("\"netcdf-thing\"") && msg.contains("turfsim-scene"),
        "{msg}"
    );

    // A scene file is not a stage state.
    let p = dir.path().join("scene.h5");
    write_scene(&p, &s).unwrap();
    let msg = read_state(&p).unwrap_err().to_string();
    assert!(
        msg.contains("\"turfsim-scene\"") && msg.contains("turfsim-state"),
        "{msg}"
    );

    // Plain HDF5 without our attributes, a text file, a missing file.
    let p = dir.path().join("plain.h5");
    hdf5::File::create(&p).unwrap().close().unwrap();
    let msg = read_scene(&p).unwrap_err().to_string();
    assert!(msg.contains("missing") && msg.contains("plain.h5"), "{msg}");
    let p = dir.path().join("text.h5");
    std::fs::write(&p, "not hdf5 at all\n").unwrap();
    assert_names_file(&read_scene(&p).unwrap_err(), &p);
    let p = dir.path().join("absent.h5");
    let e = read_scene(&p).unwrap_err();
    assert!(matches!(e, IoError::Fs { .. }), "{e}");
    assert_names_file(&e, &p);
}

/// A scene of two tubes (2 and 3 elements; `punch`: with a punch) written to `name` in
/// `dir`, then its dataset `dataset` changed in place by `edit`, as another tool would.
fn edited_scene(
    dir: &tempfile::TempDir,
    name: &str,
    punch: bool,
    dataset: &str,
    edit: impl FnOnce(&hdf5::Dataset),
) -> PathBuf {
    let p = dir.path().join(name);
    write_scene(&p, &scene(2, &[2, 3], punch)).unwrap();
    let f = hdf5::File::open_rw(&p).unwrap();
    edit(&f.dataset(dataset).unwrap());
    f.close().unwrap();
    p
}

#[test]
fn data_edited_behind_our_back_is_detected() {
    let dir = tmpdir();
    let p = edited_scene(&dir, "edited.h5", true, "tubes/positions_um", |ds| {
        let mut v: Vec<f64> = ds.read_raw().unwrap();
        v[4] += 1e-9;
        ds.write_raw(&v).unwrap();
    });
    let e = read_scene(&p).unwrap_err();
    assert!(matches!(e, IoError::HashMismatch { .. }), "{e}");
    assert_names_file(&e, &p);
}

#[test]
fn inconsistent_offsets_are_reported_not_panicked() {
    let dir = tmpdir();
    let p = edited_scene(&dir, "offsets.h5", false, "tubes/node_offsets", |ds| {
        ds.write_raw(&[0u64, u64::MAX, 7][..]).unwrap();
    });
    let e = read_scene(&p).unwrap_err();
    let msg = e.to_string();
    assert!(
        matches!(e, IoError::Corrupt { .. }) && msg.contains("node_offsets"),
        "{msg}"
    );
}

/// A float from the JSON summary (sent as its Python repr string, so exact).
fn f(v: &serde_json::Value) -> Option<f64> {
    v.as_str()?.parse().ok()
}

fn python_summary(p: &Path) -> Option<serde_json::Value> {
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/py/read_scene.py");
    let out = match Command::new("python3").arg(&script).arg(p).output() {
        Ok(o) => o,
        Err(e) => {
            ci::missing_dependency(
                "h5py interoperability test",
                &format!("cannot run python3: {e}"),
            );
            return None;
        }
    };
    if out.status.code() == Some(3) {
        let why = String::from_utf8_lossy(&out.stderr);
        let why = format!("{}; `bash .ci/setup` installs it", why.trim());
        ci::missing_dependency("h5py interoperability test", &why);
        return None;
    }
    assert!(
        out.status.success(),
        "read_scene.py failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    Some(serde_json::from_slice(&out.stdout).expect("JSON from read_scene.py"))
}

#[test]
fn h5py_reads_our_files() {
    let dir = tmpdir();
    let st = state(31, &[2, 5, 3], 4);
    let p = dir.path().join("interop.h5");
    write_state(&p, &st).unwrap();
    let Some(j) = python_summary(&p) else { return };
    let s = &st.scene;
    assert_eq!(j["format"], "turfsim-state");
    assert_eq!(j["format_version"], io::FORMAT_VERSION);
    assert_eq!(f(&j["time_us"]), Some(s.time));
    assert_eq!(j["step"].as_u64(), Some(s.step));
    assert_eq!(j["seed"].as_u64(), Some(s.generation.seed));
    assert_eq!(f(&j["cell_um"][1]), Some(s.cell[1]));
    assert_eq!(j["units_positions"], "um");
    assert_eq!(j["positions_shape"], serde_json::json!([6 + 3 + 4, 3]));
    let b = s.params.bending_stiffness_pn_um2;
    assert_eq!(f(&j["bending_stiffness_toml"]), Some(b));
    assert_eq!(f(&j["bending_stiffness_attr"]), Some(b));
    assert_eq!(f(&j["punch_z_um"]), Some(s.punch.unwrap().z));
    let tubes = j["tubes"].as_array().unwrap();
    assert_eq!(tubes.len(), 3);
    for (jt, t) in tubes.iter().zip(&s.tubes) {
        assert_eq!(jt["n_nodes"].as_u64(), Some(t.n_nodes() as u64));
        assert_eq!(jt["n_lambda"].as_u64(), Some(t.lambda.len() as u64));
        assert_eq!(f(&jt["elem_len_um"]), Some(t.elem_len));
        let p0 = t.pos(0);
        let tl = t.tan(t.n_nodes() - 1);
        for k in 0..3 {
            assert_eq!(f(&jt["first_position_um"][k]), Some(p0[k]));
            assert_eq!(f(&jt["last_tangent"][k]), Some(tl[k]));
        }
        assert_eq!(f(&jt["lambda_last_pN"]), t.lambda.last().copied());
    }
    assert_eq!(tubes[1]["base_bc"], 1); // clamped
    assert_eq!(tubes[1]["top_bc"], 2); // held
    assert_eq!(tubes[2]["base_bc"], 0); // free
    assert_eq!(j["stage"], "compress");
    assert_eq!(j["n_samples"], 4);
    assert_eq!(f(&j["series_time_us"][3]), Some(st.series[3].time));
    assert_eq!(j["series_units_stress"], "Pa");
    assert_eq!(j["snapshot_labels"][1], "strain 0.10 / é");
}

/// 50 tubes x 100 elements: write, read and hash take milliseconds (printed; the bound is
/// loose so a busy machine does not fail it).
#[test]
fn fifty_tubes_of_hundred_elements_are_fast() {
    let dir = tmpdir();
    let st = state(41, &[100; 50], 200);
    let p = dir.path().join("big.h5");
    let reps = 5;
    let t0 = Instant::now();
    for _ in 0..reps {
        write_state_atomic(&p, &st).unwrap();
    }
    let w = t0.elapsed().as_secs_f64() / reps as f64;
    let t0 = Instant::now();
    for _ in 0..reps {
        write_state(&p, &st).unwrap();
    }
    let wp = t0.elapsed().as_secs_f64() / reps as f64;
    let t0 = Instant::now();
    for _ in 0..reps {
        assert_eq!(read_state(&p).unwrap().scene.tubes.len(), 50);
    }
    let r = t0.elapsed().as_secs_f64() / reps as f64;
    let t0 = Instant::now();
    for _ in 0..reps {
        std::hint::black_box(state_content_hash(&st));
    }
    let h = t0.elapsed().as_secs_f64() / reps as f64;
    let size = std::fs::metadata(&p).unwrap().len();
    eprintln!(
        "50x100 state ({size} bytes): atomic write (2 fsyncs) {:.2} ms, plain write {:.2} ms, \
         read+verify {:.2} ms, content hash {:.2} ms",
        w * 1e3,
        wp * 1e3,
        r * 1e3,
        h * 1e3
    );
    assert!(
        w < 1.0 && wp < 1.0 && r < 1.0,
        "write {w} s, {wp} s, read {r} s"
    );
    let _ = io::FORMAT_VERSION;
}

/// A scene written by model 6 (tests/fixtures/model6_scene.h5: `turfsim scene generate
/// --tubes 4 --seed-density 50 --cone-angle 60 --elements 4` at a35009b) leaves out
/// `friction_projected_passes` and `friction_anderson_depth`, which model 6 skipped at 0.
/// Model 7 reads it as the scene it was (passes 0, depth 0, its 4 sweeps), its content hash
/// still verifies, and written again by model 7 the keys are in the file and it reads back
/// the same.
#[test]
fn a_model_6_file_reads_as_model_6_friction() {
    let fixture = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/model6_scene.h5");
    let s = read_scene(&fixture).expect("a model-6 file verifies and reads");
    assert_eq!(s.params.friction_projected_passes, 0);
    assert_eq!(s.params.friction_anderson_depth, 0);
    assert_eq!(s.params.friction_sweeps, 4);
    assert!(
        !s.params.friction_linear_passes,
        "a file written before model 8 means projected passes (model 7's)"
    );
    assert_eq!(s.tubes.len(), 4);
    let d = ModelParams::default();
    assert_eq!(
        (
            d.friction_projected_passes,
            d.friction_anderson_depth,
            d.friction_sweeps
        ),
        (16, 4, 1),
        "model 7's defaults differ from what the file means"
    );
    let dir = tmpdir();
    let p = dir.path().join("again.h5");
    write_scene(&p, &s).unwrap();
    let f = hdf5::File::open(&p).unwrap();
    let text: hdf5::types::VarLenUnicode = f.attr("params_toml").unwrap().read_scalar().unwrap();
    assert!(
        text.as_str().contains("friction_projected_passes = 0"),
        "{}",
        text.as_str()
    );
    assert!(text.as_str().contains("friction_anderson_depth = 0"));
    assert!(text.as_str().contains("friction_linear_passes = false"));
    drop(f);
    assert_eq!(read_scene(&p).unwrap(), s);
}
