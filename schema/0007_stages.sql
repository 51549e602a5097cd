-- turfsim campaign ledger, schema version 7 (PRAGMA user_version = 7): stages addressed by
-- content. Applied once, inside one exclusive transaction, by src/campaign/store/open.rs
-- (which then fills the stage ids of the jobs already planned, src/campaign/store/stages.rs).
-- Never edit a released migration: add 0008_*.sql instead and list it in open.rs MIGRATIONS.

-- A stage's identity (src/campaign/identity.rs, stage_identities: the hash of the stage it
-- starts from and of exactly the parameters it reads) and, once a job has finished it,
-- where its end state is: that job's stage-end checkpoint. Every job of the ledger whose
-- stage has this id starts from that file instead of computing the stage again.
CREATE TABLE stages (
    id           TEXT PRIMARY KEY,
    stage        TEXT NOT NULL,
    canonical    TEXT NOT NULL,                 -- the exact bytes that were hashed
    job_id       TEXT REFERENCES jobs (id),     -- the job that computed it; NULL until one has
    path         TEXT,                          -- its stage-end checkpoint (relative)
    blake3       TEXT,                          -- of that file
    content_hash TEXT,                          -- of the stage's end state
    done_at      REAL
) STRICT;

-- The stage id of each of a job's stages (NULL: not shared: a job planned before version 7
-- whose stored state depends on more than its stage reads, see stages.rs), and the job
-- whose finished stage it took instead of computing it (NULL: computed by this job).
ALTER TABLE job_stages ADD COLUMN stage_id TEXT;              -- a stages.id
ALTER TABLE job_stages ADD COLUMN reused_from TEXT;
CREATE INDEX job_stages_by_stage ON job_stages (stage_id, state);

-- A campaign's adaptive [series] (a series with a tolerance, src/campaign/series.rs): the
-- values run so far (the first active_values of the series; the others' jobs wait in
-- pending_json, made when their value runs), and once settled which value converged.
-- Absent for other campaigns.
CREATE TABLE series (
    campaign        TEXT PRIMARY KEY REFERENCES campaigns (name),
    config_json     TEXT NOT NULL,              -- spec::Series
    active_values   INTEGER NOT NULL CHECK (active_values >= 2),
    state           TEXT NOT NULL DEFAULT 'running'
                    CHECK (state IN ('running', 'converged', 'exhausted')),
    converged       TEXT,                       -- the variant name of the converged value
    evaluation_json TEXT,                       -- the last neighbour comparison (series::Check list)
    pending_json    TEXT                        -- the jobs of the values not run yet
) STRICT;
