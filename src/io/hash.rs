//! Content hashes (independent of the HDF5 encoding) and file hashes.
//!
//! The content hash is blake3 over a canonical byte stream: a version tag, then every
//! field of the object in a fixed order, numbers as little-endian bytes (f64 as its raw
//! bits, so NaN payloads and the sign of zero count), strings and sequences prefixed by
//! their length as u64, options by a 0/1 byte, struct fields preceded by their name. The
//! exact encoding is documented in `docs/files.md`. Two objects with identical bits have
//! identical hashes; any changed bit changes the hash.
//!
//! Every struct is destructured exhaustively, so adding a field to a model struct is a
//! compile error here until the field is hashed (and in `layout.rs` until it is stored).

use std::io::Read;
use std::path::Path;

use crate::model::{Diagnostics, Generation, ModelParams, Punch, Scene, Tube, Vec3};
use crate::sim::{Sample, StageState};

use super::IoError;
use super::schema::{SAMPLE_FIELDS, bc_code, interval_to_row, sample_to_row};
use crate::model::fields::Scalar;

/// Version tag at the start of every content hash stream; bump when the encoding changes.
pub const CONTENT_HASH_TAG: &str = "turfsim-content-v3";

/// Canonical encoder feeding blake3 through a buffer (many tiny `update` calls are slow).
struct Canon {
    hasher: blake3::Hasher,
    buf: Vec<u8>,
}

impl Canon {
    fn new(kind: &str) -> Canon {
        let mut c = Canon {
            hasher: blake3::Hasher::new(),
            buf: Vec::with_capacity(1 << 16),
        };
        c.str(CONTENT_HASH_TAG);
        c.str(kind);
        c
    }

    fn bytes(&mut self, b: &[u8]) {
        self.buf.extend_from_slice(b);
        if self.buf.len() >= 1 << 16 {
            self.hasher.update(&self.buf);
            self.buf.clear();
        }
    }

    fn u8(&mut self, x: u8) {
        self.bytes(&[x]);
    }

    fn u64(&mut self, x: u64) {
        self.bytes(&x.to_le_bytes());
    }

    fn i64(&mut self, x: i64) {
        self.bytes(&x.to_le_bytes());
    }

    fn f64(&mut self, x: f64) {
        self.bytes(&x.to_bits().to_le_bytes());
    }

    fn len(&mut self, n: usize) {
        self.u64(n as u64);
    }

    fn str(&mut self, s: &str) {
        self.len(s.len());
        self.bytes(s.as_bytes());
    }

    /// A struct field name.
    fn field(&mut self, name: &str) {
        self.str(name);
    }

    /// A named f64 field: the name, then the value.
    fn f64_at(&mut self, name: &str, x: f64) {
        self.field(name);
        self.f64(x);
    }

    /// A named u64 field: the name, then the value.
    fn u64_at(&mut self, name: &str, x: u64) {
        self.field(name);
        self.u64(x);
    }

    /// A named optional f64 field: the name, then the value.
    fn opt_f64_at(&mut self, name: &str, x: Option<f64>) {
        self.field(name);
        self.opt_f64(x);
    }

    fn vec3s(&mut self, v: &[Vec3]) {
        self.len(v.len());
        for x in v {
            self.f64(x[0]);
            self.f64(x[1]);
            self.f64(x[2]);
        }
    }

    fn f64s(&mut self, v: &[f64]) {
        self.len(v.len());
        for &x in v {
            self.f64(x);
        }
    }

    fn opt_f64(&mut self, x: Option<f64>) {
        match x {
            None => self.u8(0),
            Some(v) => {
                self.u8(1);
                self.f64(v);
            }
        }
    }

    /// The parameters as sorted (key, value) pairs. The keys model 6 skipped at 0
    /// ([`ModelParams::ABSENT_BEFORE_MODEL_7`]) and those model 8 added
    /// ([`ModelParams::ABSENT_BEFORE_MODEL_8`]) stay out at the value their absence means,
    /// so that the content hashes of files written before them still verify.
    fn params(&mut self, p: &ModelParams) {
        let mut fields = p.fields();
        fields.retain(|(k, v)| {
            let before_7 = ModelParams::ABSENT_BEFORE_MODEL_7
                .iter()
                .any(|&(key, value)| k == key && matches!(v, Scalar::U64(u) if *u == value));
            let before_8 = ModelParams::ABSENT_BEFORE_MODEL_8
                .iter()
                .any(|&(key, value)| k == key && matches!(v, Scalar::Bool(b) if *b == value));
            !(before_7 || before_8)
        });
        fields.sort_by(|a, b| a.0.cmp(&b.0));
        self.len(fields.len());
        for (k, v) in &fields {
            self.str(k);
            match v {
                Scalar::F64(x) => {
                    self.u8(1);
                    self.f64(*x);
                }
                Scalar::I64(i) => {
                    self.u8(2);
                    self.i64(*i);
                }
                Scalar::U64(u) => {
                    self.u8(3);
                    self.u64(*u);
                }
                Scalar::Bool(b) => {
                    self.u8(4);
                    self.u8(*b as u8);
                }
                Scalar::Str(s) => {
                    self.u8(5);
                    self.str(s);
                }
            }
        }
    }

    fn tube(&mut self, t: &Tube) {
        let Tube {
            elem_len,
            q,
            v,
            lambda,
            base,
            top,
        } = t;
        self.f64_at("elem_len", *elem_len);
        self.field("q");
        self.vec3s(q);
        self.field("v");
        self.vec3s(v);
        self.field("lambda");
        self.f64s(lambda);
        self.field("base");
        self.u8(bc_code(*base));
        self.field("top");
        self.u8(bc_code(*top));
    }

    fn scene(&mut self, s: &Scene) {
        let Scene {
            params,
            cell,
            tubes,
            time,
            step,
            punch,
            generation,
            diagnostics,
            friction,
        } = s;
        self.field("params");
        self.params(params);
        self.field("cell");
        self.f64(cell[0]);
        self.f64(cell[1]);
        self.field("tubes");
        self.len(tubes.len());
        for t in tubes {
            self.tube(t);
        }
        self.f64_at("time", *time);
        self.u64_at("step", *step);
        self.field("punch");
        match punch {
            None => self.u8(0),
            Some(Punch {
                z,
                speed,
                z_first_contact,
            }) => {
                self.u8(1);
                self.f64_at("z", *z);
                self.f64_at("speed", *speed);
                self.opt_f64_at("z_first_contact", *z_first_contact);
            }
        }
        let Generation {
            seed_density_per_um2,
            cone_angle_rad,
            walk_step_um,
            seed,
        } = generation;
        self.field("generation");
        self.f64_at("seed_density_per_um2", *seed_density_per_um2);
        self.f64_at("cone_angle_rad", *cone_angle_rad);
        self.f64_at("walk_step_um", *walk_step_um);
        self.u64_at("seed", *seed);
        let Diagnostics {
            lj_capped,
            degenerate_contacts,
            punch_attachments,
            punch_detachments,
        } = diagnostics;
        self.field("diagnostics");
        self.u64_at("lj_capped", *lj_capped);
        self.u64_at("degenerate_contacts", *degenerate_contacts);
        self.u64_at("punch_attachments", *punch_attachments);
        self.u64_at("punch_detachments", *punch_detachments);
        // Absent from the hash when empty, so that a scene without friction memory (every
        // scene of models 1-5, and any scene at rest) keeps the hash it always had.
        if !friction.is_empty() {
            self.field("friction");
            self.len(friction.len());
            for f in friction {
                self.u64(f.node as u64);
                self.u64(f.seg as u64);
                for x in f.force {
                    self.f64(x);
                }
                self.f64(f.ratio);
            }
        }
    }

    fn sample(&mut self, s: &Sample) {
        // The file's column order (one destructuring of Sample, in schema.rs).
        for x in sample_to_row(s) {
            self.f64(x);
        }
    }

    fn state(&mut self, st: &StageState) {
        let StageState {
            kind,
            scene,
            stage_step,
            stage_steps_total,
            series,
            interval,
            snapshots,
            done,
        } = st;
        self.field("kind");
        self.str(kind.name());
        self.field("scene");
        self.scene(scene);
        self.u64_at("stage_step", *stage_step);
        self.u64_at("stage_steps_total", *stage_steps_total);
        self.field("series");
        self.len(series.len());
        // Field names once for the series (it may be long), in column order.
        for name in SAMPLE_FIELDS {
            self.field(name);
        }
        for s in series {
            self.sample(s);
        }
        self.field("interval");
        let (steps, sums) = interval_to_row(interval);
        self.u64(steps);
        for x in sums {
            self.f64(x);
        }
        self.field("snapshots");
        self.len(snapshots.len());
        for (label, sc) in snapshots {
            self.str(label);
            self.scene(sc);
        }
        self.field("done");
        self.u8(*done as u8);
    }

    fn finish(mut self) -> String {
        self.hasher.update(&self.buf);
        self.hasher.finalize().to_hex().to_string()
    }
}

/// Content hash of a scene (blake3 hex of its canonical encoding).
pub fn scene_content_hash(scene: &Scene) -> String {
    let mut c = Canon::new("scene");
    c.scene(scene);
    c.finish()
}

/// Content hash of a stage state (blake3 hex of its canonical encoding): the reference
/// for "bit-identical results". Independent of HDF5 file-format details.
pub fn state_content_hash(state: &StageState) -> String {
    let mut c = Canon::new("state");
    c.state(state);
    c.finish()
}

/// blake3 hex of a file's bytes.
pub fn file_blake3(path: &Path) -> Result<String, IoError> {
    let fs_err = |op, source| IoError::Fs {
        path: path.to_path_buf(),
        op,
        cause: source,
    };
    let mut f = std::fs::File::open(path).map_err(|e| fs_err("open the file for hashing", e))?;
    let mut hasher = blake3::Hasher::new();
    let mut buf = vec![0u8; 1 << 16];
    loop {
        let n = f
            .read(&mut buf)
            .map_err(|e| fs_err("read the file for hashing", e))?;
        if n == 0 {
            break;
        }
        hasher.update(&buf[..n]);
    }
    Ok(hasher.finalize().to_hex().to_string())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::EndBc;

    fn scene() -> Scene {
        Scene {
            params: ModelParams::default(),
            cell: [1.0, 2.0],
            tubes: vec![Tube::straight(Vec3::zeros(), Vec3::z(), 3, 0.1)],
            time: 0.5,
            step: 7,
            punch: None,
            generation: Generation::default(),
            diagnostics: Diagnostics::default(),
            friction: Vec::new(),
        }
    }

    #[test]
    fn every_bit_counts() {
        let a = scene();
        let h = scene_content_hash(&a);
        assert_eq!(h, scene_content_hash(&a.clone()));
        assert_eq!(h.len(), 64);
        let mut b = a.clone();
        b.tubes[0].q[3][1] = f64::from_bits(b.tubes[0].q[3][1].to_bits() ^ 1);
        assert_ne!(h, scene_content_hash(&b));
        let (mut c, mut c2) = (a.clone(), a.clone());
        c.time = 0.0;
        c2.time = -0.0;
        assert_ne!(scene_content_hash(&c), scene_content_hash(&c2));
        let mut d = a.clone();
        d.params.friction_mu = f64::NAN;
        let mut e = a.clone();
        e.params.friction_mu = f64::from_bits(f64::NAN.to_bits() | 1);
        assert_ne!(scene_content_hash(&d), scene_content_hash(&e));
        let mut f = a.clone();
        f.punch = Some(Punch {
            z: 0.0,
            speed: 0.0,
            z_first_contact: None,
        });
        assert_ne!(h, scene_content_hash(&f));
        let mut g = a;
        g.tubes[0].top = EndBc::Held;
        assert_ne!(h, scene_content_hash(&g));
    }
}
