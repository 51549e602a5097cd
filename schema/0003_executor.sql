-- turfsim campaign ledger, schema version 3 (PRAGMA user_version = 3): which executor ran
-- each job. Applied once, inside one exclusive transaction, by src/campaign/store/open.rs. Never
-- edit a released migration: add 0004_*.sql instead and list it in open.rs MIGRATIONS.
-- 'physics' (the simulation) or 'fake' (the engine's test stand-in, TURFSIM_EXECUTOR=fake).
-- Set when a job is claimed or reserved for Slurm; NULL for jobs never started, and for
-- jobs started before version 3 (unknown). A ledger holds the results of one executor only:
-- a claim or a Slurm reservation by another executor is refused.
ALTER TABLE jobs ADD COLUMN executor TEXT;
