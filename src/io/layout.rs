//! The HDF5 layout of scene and stage-state files (version 1), documented in
//! `docs/files.md`: writing and reading, with every read checked for consistency and
//! against the content hash stored at write time.
//!
//! Every model struct is destructured or built exhaustively, so adding a field is a compile
//! error here until it is stored and read (the parameters are the exception: they travel as
//! a TOML table, so a new parameter is stored automatically and old files get its default).

use std::path::{Path, PathBuf};
use std::str::FromStr;

use hdf5_metno as hdf5;

use hdf5::types::VarLenUnicode;
use hdf5::{Dataset, File, Group, H5Type, Location};

use crate::model::{
    Diagnostics, FrictionMemory, Generation, ModelParams, Punch, Scene, Tube, Vec3,
};
use crate::sim::{StageKind, StageState};

use super::IoError;
use super::hash::{scene_content_hash, state_content_hash};
use super::schema::{
    BC_CODES, INTERVAL_SUMS, N_SERIES, SERIES_COLUMNS, bc_code, bc_from_code, interval_to_row,
    row_to_interval, row_to_sample, sample_to_row,
};
use crate::model::fields::Scalar;

/// `format` attribute of a scene file.
pub const SCENE_FORMAT: &str = "turfsim-scene";
/// `format` attribute of a stage-state (checkpoint) file.
pub const STATE_FORMAT: &str = "turfsim-state";
/// The layout version written, and the newest one this build reads.
pub const FORMAT_VERSION: u32 = 3;

/// Context for one file: turns library errors into [`IoError`]s naming the file.
struct Ctx<'a> {
    path: &'a Path,
}

impl Ctx<'_> {
    fn pb(&self) -> PathBuf {
        self.path.to_path_buf()
    }

    fn h5<T>(&self, r: hdf5::Result<T>, what: impl FnOnce() -> String) -> Result<T, IoError> {
        r.map_err(|cause| IoError::Hdf5 {
            path: self.pb(),
            what: what(),
            cause,
        })
    }

    fn corrupt(&self, what: impl Into<String>) -> IoError {
        IoError::Corrupt {
            path: self.pb(),
            what: what.into(),
        }
    }

    fn invalid(&self, what: impl Into<String>) -> IoError {
        IoError::Invalid {
            path: self.pb(),
            what: what.into(),
        }
    }

    // ---- writing ----

    fn put<T: H5Type>(&self, loc: &Location, name: &str, x: &T) -> Result<(), IoError> {
        let r = loc
            .new_attr::<T>()
            .create(name)
            .and_then(|a| a.write_scalar(x));
        self.h5(r, || {
            format!("writing attribute `{name}` of `{}`", loc.name())
        })
    }

    fn put_arr<T: H5Type>(&self, loc: &Location, name: &str, x: &[T]) -> Result<(), IoError> {
        let r = loc
            .new_attr::<T>()
            .shape([x.len()])
            .create(name)
            .and_then(|a| a.write_raw(x));
        self.h5(r, || {
            format!("writing attribute `{name}` of `{}`", loc.name())
        })
    }

    fn put_str(&self, loc: &Location, name: &str, s: &str) -> Result<(), IoError> {
        let v = VarLenUnicode::from_str(s).map_err(|e| {
            self.invalid(format!(
                "string for attribute `{name}` of `{}`: {e}",
                loc.name()
            ))
        })?;
        self.put(loc, name, &v)
    }

    fn group(&self, parent: &Group, name: &str) -> Result<Group, IoError> {
        let r = parent
            .create_group_builder()
            .obj_track_times(false)
            .create(name);
        self.h5(r, || {
            format!("creating group `{name}` in `{}`", parent.name())
        })
    }

    /// A dataset of the given shape with a `units` attribute.
    fn dataset<T: H5Type>(
        &self,
        g: &Group,
        name: &str,
        shape: &[usize],
        data: &[T],
        units: &str,
    ) -> Result<Dataset, IoError> {
        debug_assert_eq!(shape.iter().product::<usize>(), data.len());
        let r = g
            .new_dataset::<T>()
            .shape(shape)
            .obj_track_times(false)
            .create(name)
            .and_then(|ds| {
                if !data.is_empty() {
                    ds.write_raw(data)?;
                }
                Ok(ds)
            });
        let ds = self.h5(r, || format!("writing dataset `{name}` in `{}`", g.name()))?;
        self.put_str(&ds, "units", units)?;
        Ok(ds)
    }

    // ---- reading ----

    fn get<T: H5Type>(&self, loc: &Location, name: &str) -> Result<T, IoError> {
        let r = loc.attr(name).and_then(|a| a.read_scalar::<T>());
        self.h5(r, || {
            format!("reading attribute `{name}` of `{}`", loc.name())
        })
    }

    fn get_arr<T: H5Type>(&self, loc: &Location, name: &str, n: usize) -> Result<Vec<T>, IoError> {
        let r = loc.attr(name).and_then(|a| a.read_raw::<T>());
        let v = self.h5(r, || {
            format!("reading attribute `{name}` of `{}`", loc.name())
        })?;
        if v.len() != n {
            return Err(self.corrupt(format!(
                "attribute `{name}` of `{}` has {} values, expected {n}",
                loc.name(),
                v.len()
            )));
        }
        Ok(v)
    }

    fn get_str(&self, loc: &Location, name: &str) -> Result<String, IoError> {
        Ok(self.get::<VarLenUnicode>(loc, name)?.as_str().to_owned())
    }

    fn has_attr(&self, loc: &Location, name: &str) -> Result<bool, IoError> {
        let names = self.h5(loc.attr_names(), || {
            format!("listing attributes of `{}`", loc.name())
        })?;
        Ok(names.iter().any(|n| n == name))
    }

    fn open_group(&self, parent: &Group, name: &str) -> Result<Group, IoError> {
        self.h5(parent.group(name), || {
            format!("opening group `{name}` in `{}`", parent.name())
        })
    }

    fn has_group(&self, parent: &Group, name: &str) -> bool {
        parent.link_exists(name)
    }

    /// Read a whole dataset, checking its shape.
    fn get_ds<T: H5Type>(&self, g: &Group, name: &str, shape: &[usize]) -> Result<Vec<T>, IoError> {
        let ds = self.h5(g.dataset(name), || {
            format!("opening dataset `{name}` in `{}`", g.name())
        })?;
        let found = ds.shape();
        if found != shape {
            return Err(self.corrupt(format!(
                "dataset `{}/{name}` has shape {found:?}, expected {shape:?}",
                g.name()
            )));
        }
        if found.contains(&0) {
            return Ok(Vec::new());
        }
        self.h5(ds.read_raw::<T>(), || {
            format!("reading dataset `{}/{name}`", g.name())
        })
    }

    /// Length of a 1-d dataset.
    fn ds_len(&self, g: &Group, name: &str) -> Result<usize, IoError> {
        let ds = self.h5(g.dataset(name), || {
            format!("opening dataset `{name}` in `{}`", g.name())
        })?;
        match ds.shape().as_slice() {
            [n] => Ok(*n),
            s => Err(self.corrupt(format!(
                "dataset `{}/{name}` has shape {s:?}, expected one dimension",
                g.name()
            ))),
        }
    }

    fn usize_of(&self, x: u64, what: &str) -> Result<usize, IoError> {
        usize::try_from(x).map_err(|_| self.corrupt(format!("{what} = {x} does not fit in memory")))
    }
}

// ------------------------------------------------------------------------------------
// Writing
// ------------------------------------------------------------------------------------

fn write_params(c: &Ctx, g: &Group, params: &ModelParams) -> Result<(), IoError> {
    let text = toml::to_string(params)
        .map_err(|e| c.invalid(format!("parameters not representable as TOML: {e}")))?;
    c.put_str(g, "params_toml", &text)?;
    let pg = c.group(g, "params")?;
    for (k, v) in params.fields() {
        match v {
            Scalar::F64(x) => c.put(&pg, &k, &x)?,
            Scalar::I64(i) => c.put(&pg, &k, &i)?,
            Scalar::U64(u) => c.put(&pg, &k, &u)?,
            Scalar::Bool(b) => c.put(&pg, &k, &(b as u8))?,
            Scalar::Str(s) => c.put_str(&pg, &k, &s)?,
        }
    }
    Ok(())
}

fn write_tubes(c: &Ctx, g: &Group, tubes: &[Tube]) -> Result<(), IoError> {
    let tg = c.group(g, "tubes")?;
    let n_nodes: usize = tubes.iter().map(|t| t.q.len() / 2).sum();
    let n_mult: usize = tubes.iter().map(|t| t.lambda.len()).sum();
    let mut node_offsets = Vec::with_capacity(tubes.len() + 1);
    let mut lambda_offsets = Vec::with_capacity(tubes.len() + 1);
    let mut pos = Vec::with_capacity(3 * n_nodes);
    let mut tan = Vec::with_capacity(3 * n_nodes);
    let mut vel = Vec::with_capacity(3 * n_nodes);
    let mut tan_rate = Vec::with_capacity(3 * n_nodes);
    let mut lambda = Vec::with_capacity(n_mult);
    let mut elem_len = Vec::with_capacity(tubes.len());
    let mut base_bc = Vec::with_capacity(tubes.len());
    let mut top_bc = Vec::with_capacity(tubes.len());
    node_offsets.push(0u64);
    lambda_offsets.push(0u64);
    for (i, t) in tubes.iter().enumerate() {
        let Tube {
            elem_len: le,
            q,
            v,
            lambda: lam,
            base,
            top,
        } = t;
        if q.len() < 2 || q.len() % 2 != 0 {
            return Err(c.invalid(format!(
                "tube {i} has {} coordinate blocks; expected a positive even number",
                q.len()
            )));
        }
        if v.len() != q.len() {
            return Err(c.invalid(format!(
                "tube {i} has {} rate blocks for {} coordinate blocks",
                v.len(),
                q.len()
            )));
        }
        let push = |dst: &mut Vec<f64>, x: &Vec3| dst.extend_from_slice(&[x[0], x[1], x[2]]);
        for k in 0..q.len() / 2 {
            push(&mut pos, &q[2 * k]);
            push(&mut tan, &q[2 * k + 1]);
            push(&mut vel, &v[2 * k]);
            push(&mut tan_rate, &v[2 * k + 1]);
        }
        lambda.extend_from_slice(lam);
        node_offsets.push((pos.len() / 3) as u64);
        lambda_offsets.push(lambda.len() as u64);
        elem_len.push(*le);
        base_bc.push(bc_code(*base));
        top_bc.push(bc_code(*top));
    }
    c.put(&tg, "n_tubes", &(tubes.len() as u64))?;
    c.put(&tg, "n_nodes", &(n_nodes as u64))?;
    c.put(&tg, "n_multipliers", &(n_mult as u64))?;
    let nt = tubes.len();
    c.dataset(&tg, "node_offsets", &[nt + 1], &node_offsets, "1")?;
    c.dataset(&tg, "lambda_offsets", &[nt + 1], &lambda_offsets, "1")?;
    c.dataset(&tg, "elem_len_um", &[nt], &elem_len, "um")?;
    let b = c.dataset(&tg, "base_bc", &[nt], &base_bc, "1")?;
    c.put_str(&b, "codes", BC_CODES)?;
    let t = c.dataset(&tg, "top_bc", &[nt], &top_bc, "1")?;
    c.put_str(&t, "codes", BC_CODES)?;
    c.dataset(&tg, "positions_um", &[n_nodes, 3], &pos, "um")?;
    c.dataset(&tg, "tangents", &[n_nodes, 3], &tan, "1")?;
    c.dataset(&tg, "velocities_um_per_us", &[n_nodes, 3], &vel, "um/us")?;
    c.dataset(
        &tg,
        "tangent_rates_per_us",
        &[n_nodes, 3],
        &tan_rate,
        "1/us",
    )?;
    c.dataset(&tg, "lambda_pN", &[n_mult], &lambda, "pN")?;
    Ok(())
}

/// The scene layout inside group `g` (the file root, or a snapshot group).
fn write_scene_into(c: &Ctx, g: &Group, scene: &Scene) -> Result<(), IoError> {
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
    } = scene;
    c.put(g, "time_us", time)?;
    c.put(g, "step", step)?;
    c.put_arr(g, "cell_um", &cell[..])?;
    write_params(c, g, params)?;
    if let Some(Punch {
        z,
        speed,
        z_first_contact,
    }) = punch
    {
        let pg = c.group(g, "punch")?;
        c.put(&pg, "z_um", z)?;
        c.put(&pg, "speed_um_per_us", speed)?;
        if let Some(zc) = z_first_contact {
            c.put(&pg, "z_first_contact_um", zc)?;
        }
    }
    let Generation {
        seed_density_per_um2,
        cone_angle_rad,
        walk_step_um,
        seed,
    } = generation;
    let gg = c.group(g, "generation")?;
    c.put(&gg, "seed_density_per_um2", seed_density_per_um2)?;
    c.put(&gg, "cone_angle_rad", cone_angle_rad)?;
    c.put(&gg, "walk_step_um", walk_step_um)?;
    c.put(&gg, "seed", seed)?;
    let Diagnostics {
        lj_capped,
        degenerate_contacts,
        punch_attachments,
        punch_detachments,
    } = diagnostics;
    let dg = c.group(g, "diagnostics")?;
    c.put(&dg, "lj_capped", lj_capped)?;
    c.put(&dg, "degenerate_contacts", degenerate_contacts)?;
    c.put(&dg, "punch_attachments", punch_attachments)?;
    c.put(&dg, "punch_detachments", punch_detachments)?;
    if !friction.is_empty() {
        let n = friction.len();
        let fg = c.group(g, "friction")?;
        let node: Vec<u32> = friction.iter().map(|f| f.node).collect();
        let seg: Vec<u32> = friction.iter().map(|f| f.seg).collect();
        let force: Vec<f64> = friction.iter().flat_map(|f| f.force).collect();
        let ratio: Vec<f64> = friction.iter().map(|f| f.ratio).collect();
        c.dataset(&fg, "node", &[n], &node, "1")?;
        c.dataset(&fg, "segment_first_node", &[n], &seg, "1")?;
        c.dataset(&fg, "force_pN", &[n, 3], &force, "pN")?;
        c.dataset(&fg, "force_over_mu_pm", &[n], &ratio, "1")?;
    }
    write_tubes(c, g, tubes)
}

fn create_file(c: &Ctx) -> Result<File, IoError> {
    let r = File::with_options()
        .with_fapl(|p| p.libver_v18())
        .with_fcpl(|p| p.obj_track_times(false))
        .create(c.path);
    c.h5(r, || "creating the file".to_owned())
}

fn put_header(c: &Ctx, f: &File, format: &str, hash: &str) -> Result<(), IoError> {
    c.put_str(f, "format", format)?;
    c.put(f, "format_version", &FORMAT_VERSION)?;
    c.put_str(f, "writer", concat!("turfsim ", env!("CARGO_PKG_VERSION")))?;
    c.put_str(f, "content_blake3", hash)
}

fn close(c: &Ctx, f: File) -> Result<(), IoError> {
    c.h5(f.close(), || "closing the file".to_owned())
}

/// Write a scene file (not atomic; see [`super::write_scene_atomic`]).
pub fn write_scene(path: &Path, scene: &Scene) -> Result<(), IoError> {
    let c = Ctx { path };
    let f = create_file(&c)?;
    put_header(&c, &f, SCENE_FORMAT, &scene_content_hash(scene))?;
    write_scene_into(&c, &f, scene)?;
    close(&c, f)
}

/// Write a stage-state file (not atomic; see [`super::write_state_atomic`]).
pub fn write_state(path: &Path, state: &StageState) -> Result<(), IoError> {
    let c = Ctx { path };
    let StageState {
        kind,
        scene,
        stage_step,
        stage_steps_total,
        series,
        interval,
        snapshots,
        done,
    } = state;
    let f = create_file(&c)?;
    put_header(&c, &f, STATE_FORMAT, &state_content_hash(state))?;
    c.put_str(&f, "stage", kind.name())?;
    c.put(&f, "stage_step", stage_step)?;
    c.put(&f, "stage_steps_total", stage_steps_total)?;
    c.put(&f, "done", &(*done as u8))?;
    let ig = c.group(&f, "interval")?;
    let (steps, sums) = interval_to_row(interval);
    c.put(&ig, "steps", &steps)?;
    for (name, x) in INTERVAL_SUMS.iter().zip(sums) {
        c.put(&ig, name, &x)?;
    }
    write_scene_into(&c, &f, scene)?;

    let sg = c.group(&f, "series")?;
    c.put(&sg, "n_samples", &(series.len() as u64))?;
    let rows: Vec<[f64; N_SERIES]> = series.iter().map(sample_to_row).collect();
    for (j, (name, units)) in SERIES_COLUMNS.iter().enumerate() {
        let col: Vec<f64> = rows.iter().map(|r| r[j]).collect();
        c.dataset(&sg, name, &[col.len()], &col, units)?;
    }

    let ng = c.group(&f, "snapshots")?;
    c.put(&ng, "n_snapshots", &(snapshots.len() as u64))?;
    for (i, (label, sc)) in snapshots.iter().enumerate() {
        let g = c.group(&ng, &snapshot_name(i))?;
        c.put_str(&g, "label", label)?;
        write_scene_into(&c, &g, sc)?;
    }
    close(&c, f)
}

fn snapshot_name(i: usize) -> String {
    format!("{i:06}")
}

// ------------------------------------------------------------------------------------
// Reading
// ------------------------------------------------------------------------------------

fn read_params(c: &Ctx, g: &Group) -> Result<ModelParams, IoError> {
    let text = c.get_str(g, "params_toml")?;
    let mut table: toml::Table = toml::from_str(&text)
        .map_err(|e| c.corrupt(format!("attribute `params_toml` is not valid TOML: {e}")))?;
    // A file written before model 7 leaves out the keys it skipped at model 6's default.
    for (key, value) in ModelParams::ABSENT_BEFORE_MODEL_7 {
        table
            .entry(key)
            .or_insert(toml::Value::Integer(value as i64));
    }
    // Nor a file written before model 8 the keys that model 8 added.
    for (key, value) in ModelParams::ABSENT_BEFORE_MODEL_8 {
        table.entry(key).or_insert(toml::Value::Boolean(value));
    }
    // TOML text cannot carry NaN payloads: the typed attributes carry the exact bits.
    let pg = c.open_group(g, "params")?;
    let names = c.h5(pg.attr_names(), || {
        "listing the parameter attributes".to_owned()
    })?;
    for name in names {
        if let Some(toml::Value::Float(x)) = table.get(&name) {
            let exact: f64 = c.get(&pg, &name)?;
            if exact.to_bits() != x.to_bits() && !(exact.is_nan() && x.is_nan()) {
                return Err(c.corrupt(format!(
                    "parameter `{name}`: attribute {exact:e} disagrees with params_toml {x:e}"
                )));
            }
            table.insert(name, toml::Value::Float(exact));
        }
    }
    toml::Value::Table(table)
        .try_into::<ModelParams>()
        .map_err(|e| c.corrupt(format!("parameters: {e}")))
}

fn read_tubes(c: &Ctx, g: &Group) -> Result<Vec<Tube>, IoError> {
    let tg = c.open_group(g, "tubes")?;
    let nt = c.usize_of(c.get::<u64>(&tg, "n_tubes")?, "n_tubes")?;
    let nn = c.usize_of(c.get::<u64>(&tg, "n_nodes")?, "n_nodes")?;
    let nm = c.usize_of(c.get::<u64>(&tg, "n_multipliers")?, "n_multipliers")?;
    if c.ds_len(&tg, "node_offsets")? != nt.saturating_add(1) {
        return Err(c.corrupt("`tubes/node_offsets` length is not n_tubes + 1"));
    }
    let node_off: Vec<u64> = c.get_ds(&tg, "node_offsets", &[nt + 1])?;
    let lam_off: Vec<u64> = c.get_ds(&tg, "lambda_offsets", &[nt + 1])?;
    let check_offsets = |off: &[u64], total: usize, name: &str, min_step: u64| {
        let ok = off[0] == 0
            && off
                .windows(2)
                .all(|w| w[0].checked_add(min_step).is_some_and(|m| w[1] >= m))
            && off[nt] == total as u64;
        if ok {
            Ok(())
        } else {
            Err(c.corrupt(format!(
                "`tubes/{name}` is not an increasing sequence from 0 to {total}"
            )))
        }
    };
    check_offsets(&node_off, nn, "node_offsets", 1)?;
    check_offsets(&lam_off, nm, "lambda_offsets", 0)?;
    let elem_len: Vec<f64> = c.get_ds(&tg, "elem_len_um", &[nt])?;
    let base_bc: Vec<u8> = c.get_ds(&tg, "base_bc", &[nt])?;
    let top_bc: Vec<u8> = c.get_ds(&tg, "top_bc", &[nt])?;
    let pos: Vec<f64> = c.get_ds(&tg, "positions_um", &[nn, 3])?;
    let tan: Vec<f64> = c.get_ds(&tg, "tangents", &[nn, 3])?;
    let vel: Vec<f64> = c.get_ds(&tg, "velocities_um_per_us", &[nn, 3])?;
    let tan_rate: Vec<f64> = c.get_ds(&tg, "tangent_rates_per_us", &[nn, 3])?;
    let lambda: Vec<f64> = c.get_ds(&tg, "lambda_pN", &[nm])?;
    let bc = |code: u8, which: &str, i: usize| {
        bc_from_code(code).ok_or_else(|| {
            c.corrupt(format!(
                "`tubes/{which}` of tube {i} is {code}, not a boundary-condition code ({BC_CODES})"
            ))
        })
    };
    let v3 = |a: &[f64], k: usize| Vec3::new(a[3 * k], a[3 * k + 1], a[3 * k + 2]);
    let mut tubes = Vec::with_capacity(nt);
    for i in 0..nt {
        let (a, b) = (node_off[i] as usize, node_off[i + 1] as usize);
        let mut q = Vec::with_capacity(2 * (b - a));
        let mut v = Vec::with_capacity(2 * (b - a));
        for k in a..b {
            q.push(v3(&pos, k));
            q.push(v3(&tan, k));
            v.push(v3(&vel, k));
            v.push(v3(&tan_rate, k));
        }
        tubes.push(Tube {
            elem_len: elem_len[i],
            q,
            v,
            lambda: lambda[lam_off[i] as usize..lam_off[i + 1] as usize].to_vec(),
            base: bc(base_bc[i], "base_bc", i)?,
            top: bc(top_bc[i], "top_bc", i)?,
        });
    }
    Ok(tubes)
}

fn read_scene_from(c: &Ctx, g: &Group) -> Result<Scene, IoError> {
    let cell = c.get_arr::<f64>(g, "cell_um", 2)?;
    let punch = if c.has_group(g, "punch") {
        let pg = c.open_group(g, "punch")?;
        Some(Punch {
            z: c.get(&pg, "z_um")?,
            speed: c.get(&pg, "speed_um_per_us")?,
            z_first_contact: if c.has_attr(&pg, "z_first_contact_um")? {
                Some(c.get(&pg, "z_first_contact_um")?)
            } else {
                None
            },
        })
    } else {
        None
    };
    let gg = c.open_group(g, "generation")?;
    let dg = c.open_group(g, "diagnostics")?;
    let friction = if c.has_group(g, "friction") {
        let fg = c.open_group(g, "friction")?;
        let n = c.ds_len(&fg, "node")?;
        let node: Vec<u32> = c.get_ds(&fg, "node", &[n])?;
        let seg: Vec<u32> = c.get_ds(&fg, "segment_first_node", &[n])?;
        let force: Vec<f64> = c.get_ds(&fg, "force_pN", &[n, 3])?;
        let ratio: Vec<f64> = c.get_ds(&fg, "force_over_mu_pm", &[n])?;
        let f: Vec<FrictionMemory> = (0..n)
            .map(|i| FrictionMemory {
                node: node[i],
                seg: seg[i],
                force: [force[3 * i], force[3 * i + 1], force[3 * i + 2]],
                ratio: ratio[i],
            })
            .collect();
        if !f
            .windows(2)
            .all(|w| (w[0].node, w[0].seg) < (w[1].node, w[1].seg))
        {
            return Err(c.corrupt("`friction` is not sorted by (node, segment_first_node)"));
        }
        f
    } else {
        Vec::new()
    };
    Ok(Scene {
        params: read_params(c, g)?,
        cell: [cell[0], cell[1]],
        tubes: read_tubes(c, g)?,
        time: c.get(g, "time_us")?,
        step: c.get(g, "step")?,
        punch,
        generation: Generation {
            seed_density_per_um2: c.get(&gg, "seed_density_per_um2")?,
            cone_angle_rad: c.get(&gg, "cone_angle_rad")?,
            walk_step_um: c.get(&gg, "walk_step_um")?,
            seed: c.get(&gg, "seed")?,
        },
        diagnostics: Diagnostics {
            lj_capped: c.get(&dg, "lj_capped")?,
            degenerate_contacts: c.get(&dg, "degenerate_contacts")?,
            punch_attachments: c.get(&dg, "punch_attachments")?,
            punch_detachments: c.get(&dg, "punch_detachments")?,
        },
        friction,
    })
}

/// Open a file and check its `format` and `format_version`; returns the file and format.
fn open_checked(c: &Ctx, accept: &[&str]) -> Result<(File, String), IoError> {
    if let Err(source) = std::fs::metadata(c.path) {
        return Err(IoError::Fs {
            path: c.pb(),
            op: "open the file",
            cause: source,
        });
    }
    let f = c.h5(File::open(c.path), || "opening the file".to_owned())?;
    let expected = accept.join("\" or \"");
    let wrong = |found: String| IoError::WrongFormat {
        path: c.pb(),
        found,
        expected: expected.clone(),
    };
    if !c.has_attr(&f, "format")? {
        return Err(wrong("missing".to_owned()));
    }
    let format = c
        .get_str(&f, "format")
        .map_err(|_| wrong("not a string".to_owned()))?;
    if !accept.contains(&format.as_str()) {
        return Err(wrong(format!("{format:?}")));
    }
    let version: i64 = c.get(&f, "format_version")?;
    if version != FORMAT_VERSION as i64 {
        return Err(IoError::UnsupportedVersion {
            path: c.pb(),
            format,
            found: version,
            supported: FORMAT_VERSION,
        });
    }
    Ok((f, format))
}

fn check_hash(c: &Ctx, f: &File, computed: String) -> Result<(), IoError> {
    let stored = c.get_str(f, "content_blake3")?;
    if stored != computed {
        return Err(IoError::HashMismatch {
            path: c.pb(),
            stored,
            computed,
        });
    }
    Ok(())
}

/// Run a decoder, turning a panic anywhere below it (library bugs on hostile input) into
/// an error rather than letting it escape.
fn guarded<T>(path: &Path, f: impl FnOnce() -> Result<T, IoError>) -> Result<T, IoError> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)).unwrap_or_else(|_| {
        Err(IoError::Corrupt {
            path: path.to_path_buf(),
            what: "the decoder panicked on this file".to_owned(),
        })
    })
}

/// Read a scene file (or the scene of a stage-state file), verifying its content hash.
pub fn read_scene(path: &Path) -> Result<Scene, IoError> {
    guarded(path, || {
        let c = Ctx { path };
        let (f, format) = open_checked(&c, &[SCENE_FORMAT, STATE_FORMAT])?;
        if format == STATE_FORMAT {
            drop(f);
            return read_state_inner(&c).map(|s| s.scene);
        }
        let scene = read_scene_from(&c, &f)?;
        check_hash(&c, &f, scene_content_hash(&scene))?;
        Ok(scene)
    })
}

/// Read a stage-state file, verifying its content hash.
pub fn read_state(path: &Path) -> Result<StageState, IoError> {
    guarded(path, || read_state_inner(&Ctx { path }))
}

fn read_state_inner(c: &Ctx) -> Result<StageState, IoError> {
    let (f, _) = open_checked(c, &[STATE_FORMAT])?;
    let stage = c.get_str(&f, "stage")?;
    let kind = StageKind::from_name(&stage)
        .ok_or_else(|| c.corrupt(format!("unknown stage {stage:?}")))?;
    let done = match c.get::<u8>(&f, "done")? {
        0 => false,
        1 => true,
        x => return Err(c.corrupt(format!("attribute `done` is {x}, expected 0 or 1"))),
    };
    let scene = read_scene_from(c, &f)?;

    let sg = c.open_group(&f, "series")?;
    let n = c.usize_of(c.get::<u64>(&sg, "n_samples")?, "n_samples")?;
    let mut cols = Vec::with_capacity(SERIES_COLUMNS.len());
    for (name, _) in SERIES_COLUMNS {
        cols.push(c.get_ds::<f64>(&sg, name, &[n])?);
    }
    let series = (0..n)
        .map(|i| row_to_sample(std::array::from_fn(|j| cols[j][i])))
        .collect();

    let ng = c.open_group(&f, "snapshots")?;
    let ns = c.usize_of(c.get::<u64>(&ng, "n_snapshots")?, "n_snapshots")?;
    let mut snapshots = Vec::with_capacity(ns.min(1 << 16));
    for i in 0..ns {
        let g = c.open_group(&ng, &snapshot_name(i))?;
        snapshots.push((c.get_str(&g, "label")?, read_scene_from(c, &g)?));
    }
    let state = StageState {
        kind,
        scene,
        stage_step: c.get(&f, "stage_step")?,
        stage_steps_total: c.get(&f, "stage_steps_total")?,
        series,
        interval: {
            let ig = c.open_group(&f, "interval")?;
            let steps = c.get(&ig, "steps")?;
            let mut sums = [0.0; INTERVAL_SUMS.len()];
            for (x, name) in sums.iter_mut().zip(INTERVAL_SUMS) {
                *x = c.get(&ig, name)?;
            }
            row_to_interval(steps, sums)
        },
        snapshots,
        done,
    };
    check_hash(c, &f, state_content_hash(&state))?;
    Ok(state)
}
