//! What a job needs of the machine: its peak resident memory, estimated from the job's
//! parameters alone ([`job_memory_bytes`]), and the check of that need against the memory a
//! host has available ([`check_memory`]).
//!
//! The estimate is a fit to the peak resident set size of real campaign jobs (one job,
//! `--workers 1 --threads 1`, release build; docs/performance.md, "A campaign job's
//! memory"): a fixed part, a part per node of the turf (the stage state, the contact
//! engine's neighbour lists and friction arrays, the step's work arrays), and a part per
//! node and per snapshot the job keeps (the "generated" and "relaxed" scenes and one every
//! `snapshot_every_strain` of compression, each a whole scene, held more than once at the
//! analysis). [`MEMORY_MARGIN`] is laid on top.
//!
//! The campaign parser never calls the check (a file means the same on every host, issue
//! 29): `campaign plan` checks one job against the memory available, `campaign run` as many
//! jobs as it runs at once.

use super::job::{CompressParams, JobParams, TurfParams};
use super::store::{JobState, Store, StoreError};
use crate::sim::{CompressSettings, StageKind};

/// Fixed part of a job's peak memory, bytes (24 MiB): the program and its libraries (HDF5,
/// SQLite), once per process however many workers it runs. The least-squares fit of the
/// measured jobs gives 23.2 MiB (`MEASURED_JOBS` in the tests).
pub const JOB_BASE_BYTES: f64 = 24.0 * MIB;

/// Memory per node of the turf, bytes (a node: an element's end; a tube of n elements has
/// n + 1): the state being advanced and the one it started from, the contact engine's
/// neighbour lists and friction arrays, the step's work arrays. The fit gives 1116.
pub const JOB_BYTES_PER_NODE: f64 = 1120.0;

/// Memory per node and per snapshot kept, bytes. The fit gives 264: 2.3 times a scene's
/// 117 bytes a node on disk, for the snapshots are held more than once at the analysis
/// (its state starts as a copy of the compression's end, which is still held).
pub const JOB_BYTES_PER_NODE_SNAPSHOT: f64 = 270.0;

/// Factor laid over the fit, which is already at or above every measured peak (0.92 to 0.99
/// of it, 1.02 for a resumed job): room for what was not measured (other model settings,
/// other hosts' allocators and libraries).
pub const MEMORY_MARGIN: f64 = 1.25;

/// Most memory one job may need by its parameters, bytes (1 TiB): beyond it the campaign
/// parser refuses the file on any host (a turf of some 10^8 nodes: months per stage).
pub const MAX_JOB_BYTES: f64 = 1024.0 * 1024.0 * 1024.0 * 1024.0;

/// One mebibyte.
pub const MIB: f64 = 1024.0 * 1024.0;

/// Nodes of a turf: tubes x (elements per tube + 1).
pub fn turf_nodes(turf: &TurfParams) -> f64 {
    f64::from(turf.n_tubes) * (f64::from(turf.elements_per_tube) + 1.0)
}

/// Nodes of a job's turf ([`turf_nodes`]).
pub fn job_nodes(job: &JobParams) -> f64 {
    turf_nodes(&job.turf)
}

/// Whole scenes a campaign job's state carries at its end: "generated" (the relaxation
/// keeps it), and when it compresses (`compress`) "relaxed" and one every
/// `snapshot_every_strain` up to its final strain (`sim::stages`; the campaign's
/// compressions keep the default interval, `physics::compress_settings`).
pub fn snapshots_kept(compress: Option<&CompressParams>) -> u32 {
    let Some(c) = compress else {
        return 1;
    };
    let every = CompressSettings::default().snapshot_every_strain;
    // Snapshots at every multiple of `every` the strain reaches (the tolerance keeps
    // 0.11 / 0.01 = 11.000000000000002 at 11).
    2 + (c.final_strain / every - 1e-9).ceil().max(0.0) as u32
}

/// Snapshots a job keeps ([`snapshots_kept`] of its compression, if it compresses).
pub fn job_snapshots(job: &JobParams) -> u32 {
    let compresses = job.stages.contains(&StageKind::Compress);
    snapshots_kept(job.compress.as_ref().filter(|_| compresses))
}

/// The fit, without the margin: peak resident bytes of a job of `nodes` nodes that keeps
/// `snapshots` scenes.
pub fn fitted_job_bytes(nodes: f64, snapshots: u32) -> f64 {
    JOB_BASE_BYTES
        + JOB_BYTES_PER_NODE * nodes
        + JOB_BYTES_PER_NODE_SNAPSHOT * nodes * f64::from(snapshots)
}

/// Peak resident memory a job of `turf` that compresses as `compress` needs, bytes: the
/// fit times [`MEMORY_MARGIN`].
pub fn memory_bytes(turf: &TurfParams, compress: Option<&CompressParams>) -> f64 {
    MEMORY_MARGIN * fitted_job_bytes(turf_nodes(turf), snapshots_kept(compress))
}

/// Peak resident memory a job needs, bytes ([`memory_bytes`]).
pub fn job_memory_bytes(job: &JobParams) -> f64 {
    MEMORY_MARGIN * fitted_job_bytes(job_nodes(job), job_snapshots(job))
}

/// The largest need of `jobs`, bytes, with a description of that job's size (0 and an
/// empty text for no jobs).
pub fn largest_need<'a>(jobs: impl IntoIterator<Item = &'a JobParams>) -> (f64, String) {
    jobs.into_iter()
        .map(|j| (job_memory_bytes(j), describe(j)))
        .fold((0.0, String::new()), |a, b| if b.0 > a.0 { b } else { a })
}

fn describe(job: &JobParams) -> String {
    format!(
        "{} tubes x {} elements, {} nodes, {} snapshot(s) kept",
        job.turf.n_tubes,
        job.turf.elements_per_tube,
        job_nodes(job),
        job_snapshots(job)
    )
}

/// Memory available to jobs, as the caller found it.
#[derive(Debug, Clone, PartialEq)]
pub struct Available {
    /// Bytes available.
    pub bytes: f64,
    /// Where the number comes from (`MemAvailable in /proc/meminfo`).
    pub source: String,
}

/// What a plan or a run needs at once: `jobs` jobs of at most `per_job_bytes` each, in one
/// process (whose fixed part, [`JOB_BASE_BYTES`], they share).
#[derive(Debug, Clone, PartialEq)]
pub struct MemoryNeed {
    /// The largest job's estimated peak, bytes ([`job_memory_bytes`]).
    pub per_job_bytes: f64,
    /// Its size (tubes, elements, nodes, snapshots).
    pub largest: String,
    /// Jobs at once (workers of a run; 1 for a plan).
    pub jobs: usize,
    /// Workers asked for (`--workers`; None for a plan).
    pub workers: Option<usize>,
}

impl MemoryNeed {
    /// The need of one job of `jobs` (the largest), as a plan checks it.
    pub fn one_job<'a>(jobs: impl IntoIterator<Item = &'a JobParams>) -> MemoryNeed {
        let (per_job_bytes, largest) = largest_need(jobs);
        MemoryNeed {
            per_job_bytes,
            largest,
            jobs: 1,
            workers: None,
        }
    }

    /// Bytes of all the jobs at once: the process's fixed part once, the rest per job (two
    /// workers of the paper's job measured 69.9 MiB, one 45.0), margin included.
    pub fn total_bytes(&self) -> f64 {
        let shared = (MEMORY_MARGIN * JOB_BASE_BYTES).min(self.per_job_bytes);
        shared + (self.per_job_bytes - shared) * self.jobs as f64
    }
}

/// A need the available memory does not cover; its message says how much one job needs,
/// how many run at once, what is available and how to proceed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}", refusal_text(.need, .available))]
pub struct MemoryRefusal {
    /// What was asked for.
    pub need: MemoryNeed,
    /// What there is.
    pub available: Available,
}

fn refusal_text(need: &MemoryNeed, have: &Available) -> String {
    let mib = |b: f64| format!("{:.0} MiB", (b / MIB).ceil());
    let one = format!(
        "one job needs about {} (the largest: {}; the estimate of docs/performance.md, \
         \"A campaign job's memory\", margin included)",
        mib(need.per_job_bytes),
        need.largest
    );
    let have_text = format!("{:.0} MiB", (have.bytes / MIB).floor());
    let smaller = "a smaller turf (fewer tubes or elements per tube) or a smaller final strain \
                   (fewer snapshots)";
    let Some(w) = need.workers else {
        return format!(
            "{one}, more than the {have_text} available ({}). Plan {smaller}, or plan it on a machine with \
             more memory; to plan it here all the same (for `campaign submit --slurm` to larger \
             nodes), pass --ignore-memory",
            have.source
        );
    };
    let fit = (1..=need.jobs)
        .rev()
        .find(|&n| {
            MemoryNeed {
                jobs: n,
                ..need.clone()
            }
            .total_bytes()
                <= have.bytes
        })
        .unwrap_or(0);
    let how = if fit >= 1 {
        format!("Run fewer workers (--workers {fit} fits), plan {smaller}")
    } else {
        format!("Not one job fits: plan {smaller}")
    };
    format!(
        "--workers {w} runs {} job(s) at once, which need about {}: {one}; {have_text} are \
         available ({}). {how}, stop other programs, or pass --ignore-memory to run anyway",
        need.jobs,
        mib(need.total_bytes()),
        have.source,
    )
}

/// Refuse `need` when it exceeds what is `available`.
pub fn check_memory(need: &MemoryNeed, available: &Available) -> Result<(), MemoryRefusal> {
    if need.total_bytes() > available.bytes {
        return Err(MemoryRefusal {
            need: need.clone(),
            available: available.clone(),
        });
    }
    Ok(())
}

/// What `campaign run --workers workers` needs at once of the ledger `store`: its largest
/// unfinished job (pending or running; failed too with `retry_failed`) times the jobs it
/// runs at once: the workers, or fewer when fewer jobs are left and no campaign of the
/// ledger adds jobs as it goes (an `[ensemble]` or an adaptive `[series]`). None when no
/// job is left to run.
pub fn run_need(
    store: &Store,
    workers: usize,
    retry_failed: bool,
) -> Result<Option<MemoryNeed>, StoreError> {
    let mut left = std::collections::BTreeMap::new();
    let mut grows = false;
    for name in store.campaign_names()? {
        grows |= store.ensemble_of(&name)?.is_some() || store.series_state(&name)?.is_some();
        for j in store.campaign_jobs(&name)? {
            let runs = match j.state {
                JobState::Pending | JobState::Running => true,
                JobState::Failed => retry_failed,
                JobState::Done => false,
            };
            if runs {
                left.insert(j.id, j.params);
            }
        }
    }
    if left.is_empty() {
        return Ok(None);
    }
    let (per_job_bytes, largest) = largest_need(left.values());
    Ok(Some(MemoryNeed {
        per_job_bytes,
        largest,
        jobs: if grows {
            workers
        } else {
            workers.min(left.len())
        },
        workers: Some(workers),
    }))
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;
    use crate::campaign::CampaignSpec;

    /// A measured job: its size, grid point and report, the snapshots its final checkpoint
    /// holds, and its peak resident memory in KiB.
    struct Measured {
        tubes: u32,
        elements: u32,
        rho: f64,
        angle: &'static str,
        want: &'static str,
        max_strain: Option<f64>,
        snapshots: u32,
        kib: f64,
    }

    const fn m(
        (tubes, elements, rho, angle): (u32, u32, f64, &'static str),
        (want, max_strain): (&'static str, Option<f64>),
        snapshots: u32,
        kib: f64,
    ) -> Measured {
        Measured {
            tubes,
            elements,
            rho,
            angle,
            want,
            max_strain,
            snapshots,
            kib,
        }
    }

    /// Peak resident memory of real campaign jobs ("Maximum resident set size" of
    /// `/usr/bin/time -v turfsim campaign run FILE --db LEDGER --workers 1 --threads 1`,
    /// one job, release build of 5423b7e, 2026-12-24; docs/performance.md, "A campaign
    /// job's memory"). Relaxation 0.004 us, punch 30 m/s; the snapshot counts read back
    /// from the final checkpoints.
    const MEASURED_JOBS: &[Measured] = &[
        m((50, 100, 50.0, "pi/3"), ("table1", None), 1, 28_804.0),
        m((50, 100, 50.0, "pi/3"), ("modulus", None), 8, 39_020.0),
        m((50, 100, 50.0, "pi/3"), ("sigma_b", None), 13, 46_096.0),
        m(
            (50, 100, 50.0, "pi/3"),
            ("sigma_b", Some(0.21)),
            23,
            60_084.0,
        ),
        m((200, 100, 50.0, "pi/3"), ("sigma_b", None), 13, 113_944.0),
        m((450, 100, 50.0, "pi/3"), ("sigma_b", None), 13, 224_796.0),
        m((50, 400, 50.0, "pi/3"), ("table1", None), 1, 51_312.0),
        m((50, 400, 50.0, "pi/3"), ("modulus", None), 8, 87_188.0),
        m((50, 100, 100.0, "pi/3"), ("sigma_b", None), 13, 45_932.0),
        m((50, 100, 25.0, "pi/8"), ("sigma_b", None), 13, 46_512.0),
    ];

    /// The job of a one-job campaign file of that size and report.
    fn job(
        tubes: u32,
        elements: u32,
        rho: f64,
        angle: &str,
        want: &str,
        max: Option<f64>,
    ) -> JobParams {
        let text = format!(
            "[campaign]\nname = \"m\"\n[grid]\nseed_density_per_um2 = [{rho}]\n\
             cone_angle = [\"{angle}\"]\nrealizations = 1\n[turf]\nn_tubes = {tubes}\n\
             elements_per_tube = {elements}\nelement_length_um = 0.1\nwalk_step_um = 1.0\n\
             [relax]\ntime_us = 0.004\n[compress]\nspeed_um_per_us = 30\n{}\
             [report]\nwants = [\"{want}\"]\n",
            max.map_or(String::new(), |m| format!("max_strain = {m}\n"))
        );
        let spec = CampaignSpec::from_str_named(&text, Path::new("m.toml")).unwrap();
        spec.jobs[0].params.clone()
    }

    #[test]
    fn the_estimate_covers_every_measured_job_within_its_margin() {
        for x in MEASURED_JOBS {
            let &Measured {
                tubes,
                elements,
                want,
                snapshots,
                kib,
                ..
            } = x;
            let j = job(tubes, elements, x.rho, x.angle, want, x.max_strain);
            assert_eq!(job_snapshots(&j), snapshots, "{tubes} x {elements} {want}");
            let measured = kib * 1024.0;
            let fit = fitted_job_bytes(job_nodes(&j), snapshots);
            let ratio = measured / fit;
            // The fit itself is within 10 % of every measurement (0.92..0.99 of it) ...
            assert!(
                (0.9..=1.0).contains(&ratio),
                "{tubes} x {elements} {want}: measured {measured} bytes, fit {fit} ({ratio})"
            );
            // ... and the estimate, margin included, above it by at least a fifth.
            assert!(job_memory_bytes(&j) >= 1.2 * measured);
        }
        // The 50 x 100 job to strain 0.21, killed at compression step 29 000 and resumed
        // from its checkpoint: 61 680 KiB, 1.02 times the fit, still a fifth below the
        // estimate.
        let j = job(50, 100, 50.0, "pi/3", "sigma_b", Some(0.21));
        let resumed = 61_680.0 * 1024.0;
        assert!(resumed / fitted_job_bytes(job_nodes(&j), job_snapshots(&j)) < 1.03);
        assert!(job_memory_bytes(&j) >= 1.2 * resumed);
    }

    #[test]
    fn the_estimate_grows_with_nodes_and_snapshots() {
        let mut last = 0.0;
        for tubes in [4, 10, 50, 200, 450, 10_000] {
            let b = job_memory_bytes(&job(tubes, 100, 50.0, "pi/3", "sigma_b", None));
            assert!(b > last, "{tubes} tubes: {b} <= {last}");
            last = b;
        }
        let mut last = 0.0;
        for elements in [1, 100, 200, 400, 4000] {
            let b = job_memory_bytes(&job(50, elements, 50.0, "pi/3", "sigma_b", None));
            assert!(b > last, "{elements} elements: {b} <= {last}");
            last = b;
        }
        let mut last = 0;
        let mut last_b = 0.0;
        for (want, max) in [
            ("table1", None),
            ("modulus", None),
            ("sigma_b", None),
            ("sigma_b", Some(0.3)),
            ("sigma_b", Some(0.9)),
        ] {
            let j = job(50, 100, 50.0, "pi/3", want, max);
            let (s, b) = (job_snapshots(&j), job_memory_bytes(&j));
            assert!(
                s > last && b > last_b,
                "{want} {max:?}: {s} snapshots, {b} bytes"
            );
            (last, last_b) = (s, b);
        }
        // Neither the density nor the angle enters (measured: within 1 %).
        let paper = job_memory_bytes(&job(50, 100, 50.0, "pi/3", "sigma_b", None));
        assert_eq!(
            paper,
            job_memory_bytes(&job(50, 100, 25.0, "pi/8", "sigma_b", None))
        );
    }

    #[test]
    fn workers_share_the_process_and_the_refusal_says_what_to_do() {
        let paper = job(50, 100, 50.0, "pi/3", "sigma_b", None);
        let one = MemoryNeed::one_job([&paper]);
        assert_eq!(one.total_bytes(), job_memory_bytes(&paper));
        let two = MemoryNeed {
            jobs: 2,
            workers: Some(2),
            ..one.clone()
        };
        // Two workers of the paper's job measured 71 584 KiB in one process: less than two
        // jobs apart, more than the fit of one process with two jobs' variable parts.
        let measured = 71_584.0 * 1024.0;
        assert!(two.total_bytes() >= 1.2 * measured && two.total_bytes() < 2.0 * one.total_bytes());
        let have = |mib: f64| Available {
            bytes: mib * MIB,
            source: "a test".into(),
        };
        assert!(check_memory(&two, &have(1000.0)).is_ok());
        let e = check_memory(&two, &have(70.0)).unwrap_err().to_string();
        assert!(e.contains("--workers 2 runs 2 job(s) at once"), "{e}");
        assert!(e.contains("one job needs about 58 MiB"), "{e}");
        assert!(
            e.contains("50 tubes x 100 elements, 5050 nodes, 13 snapshot(s) kept"),
            "{e}"
        );
        assert!(e.contains("70 MiB are available (a test)"), "{e}");
        assert!(e.contains("--workers 1 fits"), "{e}");
        assert!(e.contains("--ignore-memory"), "{e}");
        let e = check_memory(&two, &have(10.0)).unwrap_err().to_string();
        assert!(e.contains("Not one job fits"), "{e}");
        let e = check_memory(&one, &have(10.0)).unwrap_err().to_string();
        assert!(e.starts_with("one job needs about 58 MiB"), "{e}");
        assert!(e.contains("more than the 10 MiB available (a test)"), "{e}");
        assert!(e.contains("campaign submit --slurm"), "{e}");
    }
}
