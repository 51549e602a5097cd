//! A cheap deterministic stand-in for the physics, for tests of the worker pool (selected
//! in the binary by `TURFSIM_EXECUTOR=fake`).
//!
//! generate: straight tilted tubes at seeds drawn from the generation's stage identity
//! (splitmix64), done at once; every stage runs under its own model keys
//! ([`JobParams::stage_model`]), as the physics does. relax: `round(time_us / time_step_us)` steps of a nonlinear update of every
//! coordinate (so any lost or repeated step changes the bits). compress: a punch moving down
//! at the job's speed until the job's final strain, pushing nodes below it. analyse: one step.
//! Tubes are updated independently (split over `threads`), and sums run in tube order, so the
//! result is the same for any thread count.
//!
//! Environment (read by [`FakeExecutor::from_env`]): `TURFSIM_FAKE_STEP_SLEEP_US` sleeps that
//! long per step (so a test can kill mid-stage); `TURFSIM_FAKE_FAIL=relax@30` fails at that
//! stage step (with `TURFSIM_FAKE_FAIL_REALIZATION=3`, only the jobs of realization 3, as
//! a turf that blows up does); `TURFSIM_FAKE_PANIC=relax@30` panics there (a bug in a stage, for the pool's
//! panic handling).

use std::time::Duration;

use super::EnvError;
use super::job::JobParams;
use super::workers::{StageError, StageExecutor};
use crate::model::{Diagnostics, Generation, Punch, Scene, Tube, Vec3};
use crate::sim::{Sample, StageKind, StageState};

/// The fake executor.
#[derive(Debug, Clone, Default)]
pub struct FakeExecutor {
    /// Sleep per step.
    pub step_sleep: Duration,
    /// Fail at (stage, step).
    pub fail_at: Option<(StageKind, u64)>,
    /// Only the jobs of this realization fail at `fail_at` (None: every job).
    pub fail_realization: Option<u32>,
    /// Panic at (stage, step).
    pub panic_at: Option<(StageKind, u64)>,
}

/// `stage@step` from the environment variable `var`, if set.
fn stage_step_from_env(var: &str) -> Result<Option<(StageKind, u64)>, EnvError> {
    let Ok(v) = std::env::var(var) else {
        return Ok(None);
    };
    let bad = |why: &str| EnvError(format!("{var}={v}: {why}"));
    let (s, n) = v
        .split_once('@')
        .ok_or_else(|| bad("expected stage@step"))?;
    let k = StageKind::from_name(s).ok_or_else(|| bad("unknown stage"))?;
    let n = n.parse().map_err(|_| bad("bad step"))?;
    Ok(Some((k, n)))
}

struct SplitMix(u64);

impl SplitMix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

impl FakeExecutor {
    /// Configured from the environment (see the module documentation).
    pub fn from_env() -> Result<FakeExecutor, EnvError> {
        let step_sleep = match std::env::var("TURFSIM_FAKE_STEP_SLEEP_US") {
            Ok(v) => Duration::from_micros(v.parse().map_err(|_| {
                EnvError(format!("TURFSIM_FAKE_STEP_SLEEP_US={v}: not an integer"))
            })?),
            Err(_) => Duration::ZERO,
        };
        let fail_at = stage_step_from_env("TURFSIM_FAKE_FAIL")?;
        let fail_realization = match std::env::var("TURFSIM_FAKE_FAIL_REALIZATION") {
            Ok(v) => Some(v.parse().map_err(|_| {
                EnvError(format!(
                    "TURFSIM_FAKE_FAIL_REALIZATION={v}: not a realization number"
                ))
            })?),
            Err(_) => None,
        };
        let panic_at = stage_step_from_env("TURFSIM_FAKE_PANIC")?;
        Ok(FakeExecutor {
            step_sleep,
            fail_at,
            fail_realization,
            panic_at,
        })
    }
}

/// The seed of a job's turf: the first 8 bytes of its generation's stage identity, so
/// every job with that generation (a speed series, say) draws the same turf.
fn generation_seed(job: &JobParams) -> u64 {
    let g = super::identity::stage_identities(job)
        .into_iter()
        .find(|s| s.kind == StageKind::Generate)
        .map_or_else(|| job.seed.to_le_bytes().to_vec(), |s| s.id.into_bytes());
    let h = blake3::hash(&g);
    u64::from_le_bytes(h.as_bytes()[..8].try_into().expect("8 bytes"))
}

fn relax_tube(t: &mut Tube, time: f64, h: f64) {
    for k in 2..t.q.len() {
        let q = t.q[k];
        let f = Vec3::new(
            crate::detmath::sin(3.1 * q.y + time),
            crate::detmath::cos(2.3 * q.x - time),
            -0.2 * crate::detmath::sin(1.7 * q.z),
        );
        t.v[k] = t.v[k] * 0.9 + f * h;
        t.q[k] += t.v[k] * 1e-3;
    }
}

fn compress_tube(t: &mut Tube, z: f64) -> f64 {
    let mut pushed = 0.0;
    for k in (0..t.q.len()).step_by(2) {
        if t.q[k].z > z {
            pushed += t.q[k].z - z;
            t.q[k].z = z;
        }
    }
    pushed
}

fn for_tubes<F: Fn(&mut Tube) -> f64 + Sync>(tubes: &mut [Tube], threads: usize, f: F) -> f64 {
    let mut out = vec![0.0; tubes.len()];
    if threads <= 1 || tubes.len() < 2 {
        for (t, o) in tubes.iter_mut().zip(out.iter_mut()) {
            *o = f(t);
        }
    } else {
        let chunk = tubes.len().div_ceil(threads);
        std::thread::scope(|s| {
            for (ts, os) in tubes.chunks_mut(chunk).zip(out.chunks_mut(chunk)) {
                let f = &f;
                s.spawn(move || {
                    for (t, o) in ts.iter_mut().zip(os.iter_mut()) {
                        *o = f(t);
                    }
                });
            }
        });
    }
    // Fixed-order reduction.
    out.iter().sum()
}

fn top_z(scene: &Scene) -> f64 {
    scene
        .tubes
        .iter()
        .map(|t| t.q[t.q.len() - 2].z)
        .fold(f64::NEG_INFINITY, f64::max)
}

impl StageExecutor for FakeExecutor {
    fn name(&self) -> &'static str {
        "fake"
    }

    /// Pseudo-measurements drawn from the job's seed (uniform, +-30 % around 1 for every
    /// observable): deterministic, and spread like an ensemble, so that adaptive ensembles
    /// can be tested without physics.
    fn observables(&self, job: &JobParams, _last: &StageState) -> Vec<(String, f64)> {
        let mut rng = SplitMix(job.seed ^ 0x0b5e_7ab1_e5ee_d000);
        super::spec::OBSERVABLES
            .iter()
            .map(|(name, _)| (name.to_string(), 1.0 + 0.6 * (rng.unit() - 0.5)))
            .collect()
    }

    /// Of the relaxation's end, `relax_end_step`: its stage step count (so that tests see
    /// a stage's measurement recorded whichever run finished the stage, a resumed one
    /// included).
    fn stage_observables(&self, _job: &JobParams, end: &StageState) -> Vec<(String, f64)> {
        if end.kind == StageKind::Relax {
            vec![("relax_end_step".to_string(), end.stage_step as f64)]
        } else {
            Vec::new()
        }
    }

    fn start(
        &self,
        job: &JobParams,
        kind: StageKind,
        prev: Option<&StageState>,
    ) -> Result<StageState, StageError> {
        let dt = job.stage_model(kind).time_step_us;
        let (scene, total, done) = match kind {
            StageKind::Generate => {
                let n = job.turf.n_tubes as usize;
                let side = (n as f64 / job.seed_density_per_um2).sqrt();
                let mut rng = SplitMix(generation_seed(job));
                let alpha = job.cone_angle_rad();
                let tubes = (0..n)
                    .map(|_| {
                        let base = Vec3::new(rng.unit() * side, rng.unit() * side, 0.0);
                        let th = rng.unit() * std::f64::consts::TAU;
                        let ph = (rng.unit() - 0.5) * alpha * 0.5;
                        let dir = Vec3::new(
                            crate::detmath::sin(ph) * crate::detmath::cos(th),
                            crate::detmath::sin(ph) * crate::detmath::sin(th),
                            crate::detmath::cos(ph),
                        );
                        Tube::straight(
                            base,
                            dir,
                            job.turf.elements_per_tube as usize,
                            job.turf.element_length_um,
                        )
                    })
                    .collect();
                let scene = Scene {
                    params: job.generation_model(),
                    cell: [side, side],
                    tubes,
                    time: 0.0,
                    step: 0,
                    punch: None,
                    generation: Generation {
                        seed_density_per_um2: job.seed_density_per_um2,
                        cone_angle_rad: alpha,
                        walk_step_um: job.turf.walk_step_um,
                        seed: generation_seed(job),
                    },
                    diagnostics: Diagnostics::default(),
                    friction: Vec::new(),
                };
                (scene, 0, true)
            }
            StageKind::Relax => {
                let p = prev.ok_or(StageError::MissingInput {
                    stage: "relax",
                    what: "the generated turf",
                })?;
                let n = ((job.relax.time_us / dt).round() as u64).max(1);
                let mut scene = p.scene.clone();
                scene.params = job.relax_model();
                (scene, n, false)
            }
            StageKind::Compress => {
                let p = prev.ok_or(StageError::MissingInput {
                    stage: "compress",
                    what: "the relaxed turf",
                })?;
                let c = job.compress.as_ref().ok_or(StageError::NoCompression)?;
                let mut scene = p.scene.clone();
                scene.params = job.compress_model();
                let z0 = top_z(&scene);
                scene.punch = Some(Punch {
                    z: z0,
                    speed: c.speed_um_per_us,
                    z_first_contact: Some(z0),
                });
                let n = ((c.final_strain * z0) / (c.speed_um_per_us * dt))
                    .ceil()
                    .max(1.0) as u64;
                (scene, n, false)
            }
            StageKind::Analyse => {
                let p = prev.ok_or(StageError::MissingInput {
                    stage: "analyse",
                    what: "a state",
                })?;
                (p.scene.clone(), 1, false)
            }
        };
        Ok(StageState::at_start(kind, scene, total, Vec::new(), done))
    }

    fn advance(
        &self,
        job: &JobParams,
        state: &mut StageState,
        max_steps: u64,
        threads: usize,
    ) -> Result<(), StageError> {
        let dt = state.scene.params.time_step_us;
        for _ in 0..max_steps {
            if state.done {
                break;
            }
            if self.fail_at == Some((state.kind, state.stage_step))
                && self.fail_realization.is_none_or(|r| r == job.realization)
            {
                return Err(StageError::Injected("TURFSIM_FAKE_FAIL"));
            }
            if self.panic_at == Some((state.kind, state.stage_step)) {
                panic!("injected panic (TURFSIM_FAKE_PANIC)");
            }
            if !self.step_sleep.is_zero() {
                std::thread::sleep(self.step_sleep);
            }
            let time = state.scene.time;
            let mut sample = Sample {
                time,
                punch_z: f64::NAN,
                ..Default::default()
            };
            match state.kind {
                StageKind::Generate => {}
                StageKind::Relax => {
                    sample.kinetic_energy = for_tubes(&mut state.scene.tubes, threads, |t| {
                        relax_tube(t, time, 0.5);
                        t.v.iter().map(|v| v.norm_squared()).sum()
                    });
                }
                StageKind::Compress => {
                    let punch = state.scene.punch.as_mut().ok_or(StageError::MissingInput {
                        stage: "compress",
                        what: "a punch",
                    })?;
                    punch.z -= punch.speed * dt;
                    let (z, z0) = (punch.z, punch.z_first_contact.unwrap_or(punch.z));
                    let f = for_tubes(&mut state.scene.tubes, threads, |t| compress_tube(t, z));
                    sample.punch_z = z;
                    sample.punch_force = f;
                    sample.strain = (z0 - z) / z0;
                    sample.stress = f / state.scene.cell_area();
                }
                StageKind::Analyse => {
                    sample.bending_energy = for_tubes(&mut state.scene.tubes, 1, |t| {
                        t.q.iter().step_by(2).map(|q| q.z).sum()
                    });
                    state
                        .snapshots
                        .push(("analysed".to_string(), state.scene.clone()));
                }
            }
            state.scene.time += dt;
            state.scene.step += 1;
            state.stage_step += 1;
            if state.stage_step.is_multiple_of(10) || state.kind == StageKind::Analyse {
                state.series.push(sample);
            }
            if state.stage_step >= state.stage_steps_total {
                state.done = true;
            }
        }
        Ok(())
    }
}
