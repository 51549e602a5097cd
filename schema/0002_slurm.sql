-- turfsim campaign ledger, schema version 2 (PRAGMA user_version = 2): Slurm job arrays.
-- Applied once, inside one exclusive transaction, by src/campaign/store/open.rs. Never edit a
-- released migration: add 0003_*.sql instead and list it in open.rs MIGRATIONS.
-- Only the submitting host writes these tables (`campaign submit`, `collect`, `status`);
-- array tasks never open the ledger: they write manifests in their job folders, which
-- collect merges (src/campaign/slurm/mod.rs).

-- One `campaign submit --slurm` = one Slurm job array.
CREATE TABLE slurm_submissions (
    id           INTEGER PRIMARY KEY,           -- names the folder slurm/<id>/
    campaign     TEXT NOT NULL REFERENCES campaigns (name),
    dir          TEXT NOT NULL,                 -- slurm/<id>, relative to the ledger's folder
    array_job_id TEXT,                          -- sbatch's answer (SLURM_ARRAY_JOB_ID); NULL until then
    cluster      TEXT,                          -- when sbatch named one (--parsable "id;cluster")
    n_tasks      INTEGER NOT NULL CHECK (n_tasks >= 1),
    options_json TEXT NOT NULL,                 -- the SlurmSettings used
    state        TEXT NOT NULL DEFAULT 'reserved'
                 CHECK (state IN ('reserved', 'submitted', 'refused', 'closed')),
    note         TEXT,                          -- sbatch's error when refused
    submitted_at REAL NOT NULL,
    closed_at    REAL
) STRICT;

-- The tasks of an array: task_index = SLURM_ARRAY_TASK_ID, one job each.
CREATE TABLE slurm_tasks (
    submission     INTEGER NOT NULL REFERENCES slurm_submissions (id),
    task_index     INTEGER NOT NULL,
    job_id         TEXT NOT NULL REFERENCES jobs (id),
    open           INTEGER NOT NULL DEFAULT 1 CHECK (open IN (0, 1)),  -- Slurm may still run it
    slurm_job_id   TEXT,                        -- the task's own SLURM_JOB_ID
    slurm_state    TEXT,                        -- last state seen (PENDING, RUNNING, COMPLETED, TIMEOUT, ...)
    slurm_reason   TEXT,
    slurm_node     TEXT,
    slurm_elapsed  TEXT,
    restarts       INTEGER NOT NULL DEFAULT 0,  -- requeues seen (scontrol Restarts)
    exit_code      TEXT,                        -- "code:signal"
    seen_by        TEXT,                        -- squeue, scontrol, sacct, or none
    seen_at        REAL,
    manifest_seq   INTEGER NOT NULL DEFAULT 0,  -- last manifest write merged
    manifest_state TEXT,                        -- running, done, failed, interrupted
    note           TEXT,
    PRIMARY KEY (submission, task_index)
) STRICT;
-- A job is in at most one task that Slurm may still run.
CREATE UNIQUE INDEX slurm_tasks_open_job ON slurm_tasks (job_id) WHERE open = 1;
CREATE INDEX slurm_tasks_by_job ON slurm_tasks (job_id, submission);
