-- turfsim campaign ledger, schema version 4 (PRAGMA user_version = 4): adaptive ensembles.
-- Applied once, inside one exclusive transaction, by src/campaign/store/open.rs. Never edit a
-- released migration: add 0005_*.sql instead and list it in open.rs MIGRATIONS.

-- A campaign's [ensemble] settings (absent: fixed realizations), as the plan wrote them.
CREATE TABLE ensembles (
    campaign    TEXT PRIMARY KEY REFERENCES campaigns (name),
    config_json TEXT NOT NULL                   -- spec::Ensemble
) STRICT;

-- What the executor measured on a finished job (StageExecutor::observables); value NULL
-- where the measurement is undefined (a NaN). Written with the job's final hash.
CREATE TABLE job_observables (
    job_id TEXT NOT NULL REFERENCES jobs (id),
    name   TEXT NOT NULL,
    value  REAL,
    PRIMARY KEY (job_id, name)
) STRICT;
