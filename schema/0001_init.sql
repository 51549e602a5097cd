-- turfsim campaign ledger, schema version 1 (PRAGMA user_version = 1).
-- Applied once, inside one exclusive transaction, by src/campaign/store/open.rs. Never edit a
-- released migration: add 0002_*.sql instead and list it in open.rs MIGRATIONS.
-- Times are seconds since the Unix epoch (REAL). Paths are relative to the ledger's folder.

-- A campaign file that was planned into this ledger (latest plan wins).
CREATE TABLE campaigns (
    name        TEXT PRIMARY KEY,
    spec_path   TEXT NOT NULL,
    spec_blake3 TEXT NOT NULL,
    planned_at  REAL NOT NULL
) STRICT;

-- One job = one grid point x realization. id = blake3(canonical), see src/campaign/identity.rs.
CREATE TABLE jobs (
    seq          INTEGER PRIMARY KEY,           -- planning order; claims go in this order
    id           TEXT NOT NULL UNIQUE,
    canonical    TEXT NOT NULL,                 -- the exact bytes that were hashed
    params_json  TEXT NOT NULL,                 -- JobParams handed to the executor
    ckpt_every   INTEGER NOT NULL CHECK (ckpt_every >= 1),
    ckpt_keep    INTEGER NOT NULL CHECK (ckpt_keep >= 1),
    state        TEXT NOT NULL DEFAULT 'pending'
                 CHECK (state IN ('pending', 'running', 'done', 'failed')),
    worker       TEXT,                          -- host:pid:index of the lease holder
    attempt      INTEGER NOT NULL DEFAULT 0,    -- claims so far; also the lease fence token
    lease_until  REAL,
    heartbeat_at REAL,
    error        TEXT,
    final_content_hash TEXT,                    -- state_content_hash of the last stage
    created_at   REAL NOT NULL,
    finished_at  REAL
) STRICT;
CREATE INDEX jobs_by_state ON jobs (state, seq);

-- Which jobs the latest plan of each campaign lists (active = 1). Retired jobs stay.
CREATE TABLE campaign_jobs (
    campaign TEXT NOT NULL REFERENCES campaigns (name),
    job_id   TEXT NOT NULL REFERENCES jobs (id),
    active   INTEGER NOT NULL DEFAULT 1 CHECK (active IN (0, 1)),
    PRIMARY KEY (campaign, job_id)
) STRICT;
CREATE INDEX campaign_jobs_by_job ON campaign_jobs (job_id, active);

-- The stages each job runs, in order (ord), with their progress.
CREATE TABLE job_stages (
    job_id      TEXT NOT NULL REFERENCES jobs (id),
    ord         INTEGER NOT NULL,
    stage       TEXT NOT NULL,
    state       TEXT NOT NULL DEFAULT 'pending'
                CHECK (state IN ('pending', 'running', 'done', 'failed')),
    step        INTEGER NOT NULL DEFAULT 0,
    steps_total INTEGER,
    rate        REAL,                           -- steps per second, last measured
    started_at  REAL,
    finished_at REAL,
    PRIMARY KEY (job_id, ord)
) STRICT;

-- Every checkpoint file written (status 'bad' once it failed verification, 'pruned' once
-- deleted to save space; stage-end checkpoints are never pruned).
CREATE TABLE checkpoints (
    id           INTEGER PRIMARY KEY,
    job_id       TEXT NOT NULL REFERENCES jobs (id),
    ord          INTEGER NOT NULL,
    stage        TEXT NOT NULL,
    step         INTEGER NOT NULL,
    path         TEXT NOT NULL,
    blake3       TEXT NOT NULL,                 -- of the file's bytes
    content_hash TEXT NOT NULL,                 -- of the state (format independent)
    stage_done   INTEGER NOT NULL CHECK (stage_done IN (0, 1)),
    status       TEXT NOT NULL DEFAULT 'ok' CHECK (status IN ('ok', 'bad', 'pruned')),
    note         TEXT,
    created_at   REAL NOT NULL,
    UNIQUE (job_id, ord, step)
) STRICT;
