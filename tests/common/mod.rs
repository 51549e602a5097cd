//! Fixtures shared by the campaign tests (each `tests/*.rs` file is a crate of its own and
//! takes this module with `mod common;`): the small campaign files they plan and run, and
//! the helpers that run the `turfsim` binary on them.

// Each test crate uses a part of this module.
#![allow(dead_code)]

pub mod ci;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output};
use std::time::{Duration, Instant};

use turfsim::campaign::Store;
use turfsim::campaign::store::JobState;

/// What every test campaign file starts with: `[campaign]` (its name), `[grid]` (densities,
/// angles and the `sampling` lines after them, as written) and `[turf]`: 8 tubes of
/// `elements` elements of 0.1 um on a 1 um walk step.
fn campaign_head(
    name: &str,
    densities: &str,
    angles: &str,
    sampling: &str,
    elements: u32,
) -> String {
    format!(
        r#"
[campaign]
name = "{name}"

[grid]
seed_density_per_um2 = {densities}
cone_angle = {angles}
{sampling}

[turf]
n_tubes = 8
elements_per_tube = {elements}
element_length_um = 0.1
walk_step_um = 1.0
"#
    )
}

/// A small campaign for the fake executor (`TURFSIM_EXECUTOR=fake`): 8 tubes of 6
/// elements, a 1 ns step, compression at 1 m/s, a checkpoint every 24 steps, `sigma_b`
/// wanted. [`FakeCampaign::toml`] writes it; the fields are what the tests vary.
#[derive(Debug, Clone, Copy)]
pub struct FakeCampaign<'a> {
    /// `campaign.name`.
    pub name: &'a str,
    /// `grid.seed_density_per_um2`, a TOML array.
    pub densities: &'a str,
    /// `grid.cone_angle`, a TOML array.
    pub angles: &'a str,
    /// The lines after `grid.cone_angle`: `realizations = N`, or an `[ensemble]` table
    /// (then starting with an empty line).
    pub sampling: &'a str,
    /// `relax.time_us`, as written.
    pub relax_time_us: &'a str,
    /// `checkpoint.keep`.
    pub keep: u32,
    /// Text after the `[report]` table (for example a `[slurm]` table), as written.
    pub tail: &'a str,
}

impl Default for FakeCampaign<'_> {
    fn default() -> Self {
        FakeCampaign {
            name: "c",
            densities: "[50]",
            angles: r#"["pi/3"]"#,
            sampling: "realizations = 1",
            relax_time_us: "0.3",
            keep: 3,
            tail: "",
        }
    }
}

impl FakeCampaign<'_> {
    /// The campaign file's text.
    pub fn toml(&self) -> String {
        let FakeCampaign {
            name,
            densities,
            angles,
            sampling,
            relax_time_us,
            keep,
            tail,
        } = self;
        let head = campaign_head(name, densities, angles, sampling, 6);
        format!(
            r#"{head}
[model]
time_step_us = 0.001

[relax]
time_us = {relax_time_us}

[compress]
speed_um_per_us = 1.0

[checkpoint]
every_steps = 24
keep = {keep}

[report]
wants = ["sigma_b"]
{tail}"#
        )
    }
}

/// A tiny campaign for the physics executor: one cone angle, one realization, 8 tubes of
/// 16 elements (1.6 um) on a 1 um walk step, model 6's friction. Tubes longer than the walk
/// step w, so every tube is curved: a straight inextensible tube clamped at the base and
/// stuck to the punch cannot shorten at all (the projection cannot converge at 3 m/s), see
/// docs/compression.md.
#[derive(Debug, Clone, Copy)]
pub struct PhysicsCampaign<'a> {
    /// `campaign.name`.
    pub name: &'a str,
    /// `grid.seed_density_per_um2`, a TOML array.
    pub densities: &'a str,
    /// `relax.time_us`, as written.
    pub relax_time_us: &'a str,
    /// `compress.speed_um_per_us`, as written; None: no `[compress]` table.
    pub compress_speed: Option<&'a str>,
    /// `checkpoint.every_steps`.
    pub every_steps: u32,
    /// `report.wants`, a TOML array.
    pub wants: &'a str,
}

impl PhysicsCampaign<'_> {
    /// The campaign file's text.
    pub fn toml(&self) -> String {
        let PhysicsCampaign {
            name,
            densities,
            relax_time_us,
            compress_speed,
            every_steps,
            wants,
        } = self;
        let compress = compress_speed
            .map(|v| format!("[compress]\nspeed_um_per_us = {v}\n\n"))
            .unwrap_or_default();
        let head = campaign_head(name, densities, r#"["pi/3"]"#, "realizations = 1", 16);
        format!(
            r#"{head}
[model]
# Model 6's friction: these campaigns test the engine (checkpoints, reuse, reports,
# Slurm), not the friction, and model 7's passes cost 5-7x a step.
friction_projected_passes = 0
friction_sweeps = 4

[relax]
time_us = {relax_time_us}

{compress}[checkpoint]
every_steps = {every_steps}

[report]
wants = {wants}
"#
        )
    }
}

/// `turfsim campaign ARGS --db LEDGER` with the fake executor and none of its test hooks
/// (slow steps, paused checkpoint writes, injected failures) inherited.
pub fn fake_campaign_cmd(ledger: &Path, args: &[&str]) -> Command {
    let mut k = Command::new(env!("CARGO_BIN_EXE_turfsim"));
    k.arg("campaign").args(args).arg("--db").arg(ledger);
    k.env("TURFSIM_EXECUTOR", "fake")
        .env_remove("TURFSIM_FAKE_STEP_SLEEP_US")
        .env_remove("TURFSIM_CKPT_PAUSE_MS")
        .env_remove("TURFSIM_FAKE_FAIL")
        .env_remove("TURFSIM_FAULT_WRITES")
        .env_remove("TURFSIM_FAULT_BACKOFF_MS");
    k
}

/// `out`, after asserting the command succeeded (its stderr in the message if not).
pub fn ok(out: Output) -> Output {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// `turfsim ARGS` run in `dir` with the physics executor: its stdout (panics with its
/// stderr if it fails).
pub fn turfsim_physics(dir: &Path, args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_turfsim"))
        .current_dir(dir)
        .args(args)
        .env_remove("TURFSIM_EXECUTOR")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// A campaign file in a temporary folder, planned (fake executor) into
/// `<folder>/run/ledger.sqlite`.
pub struct Camp {
    /// The temporary folder (removed on drop).
    pub dir: tempfile::TempDir,
    /// The campaign file.
    pub file: PathBuf,
    /// The ledger.
    pub ledger: PathBuf,
}

impl Camp {
    /// Write `text` as `<temporary folder>/<file_name>` and plan it.
    pub fn planned(file_name: &str, text: &str) -> Camp {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join(file_name);
        std::fs::write(&file, text).unwrap();
        let ledger = dir.path().join("run").join("ledger.sqlite");
        let c = Camp { dir, file, ledger };
        ok(c.cmd(&["plan"]).arg(&c.file).output().unwrap());
        c
    }

    /// [`fake_campaign_cmd`] on this ledger.
    pub fn cmd(&self, args: &[&str]) -> Command {
        fake_campaign_cmd(&self.ledger, args)
    }
}

/// (job id, final content hash) of every job of `ledger`, each asserted done.
pub fn final_hashes(ledger: &Path) -> Vec<(String, String)> {
    let s = Store::open_existing(ledger).unwrap();
    s.job_summaries()
        .unwrap()
        .into_iter()
        .map(|j| {
            assert_eq!(j.state, JobState::Done, "job {}", j.id);
            (j.id, j.final_hash.expect("final hash"))
        })
        .collect()
}

/// [`final_hashes`] of an uninterrupted local run (fake executor) of the campaign `text`.
pub fn fake_reference(text: &str) -> Vec<(String, String)> {
    let c = Camp::planned("c.toml", text);
    ok(c.cmd(&["run"]).output().unwrap());
    final_hashes(&c.ledger)
}

/// Poll `cond` every 5 ms until it holds; panics if `child` exits first or after 60 s.
pub fn wait_for(child: &mut Child, what: &str, mut cond: impl FnMut() -> bool) {
    let t0 = Instant::now();
    while !cond() {
        if let Some(st) = child.try_wait().unwrap() {
            let mut err = String::new();
            if let Some(e) = child.stderr.as_mut() {
                use std::io::Read;
                let _ = e.read_to_string(&mut err);
            }
            panic!("the child process exited ({st}) before {what}; its stderr:\n{err}");
        }
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "timed out waiting for {what}"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}
