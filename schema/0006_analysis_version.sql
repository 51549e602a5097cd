-- turfsim campaign ledger, schema version 6 (PRAGMA user_version = 6): the analysis version
-- of a job's recorded observables. Applied once, inside one exclusive transaction, by
-- src/campaign/store/open.rs. Never edit a released migration: add 0007_*.sql instead and list
-- it in open.rs MIGRATIONS.

-- The analysis (crate::analysis::ANALYSIS_VERSION) that measured the observables in
-- job_observables. NULL: recorded before analysis versions existed, i.e. by
-- turfsim-analysis/1 (E the steepest 0.005 window). `campaign report` re-measures the
-- observables of a job whose version differs from its own from the job's final
-- checkpoint, and records them with its version; the job's id and model are unchanged.
ALTER TABLE jobs ADD COLUMN analysis_version TEXT;
