-- turfsim campaign ledger, schema version 5 (PRAGMA user_version = 5): [[variant]] labels.
-- Applied once, inside one exclusive transaction, by src/campaign/store/open.rs. Never edit a
-- released migration: add 0006_*.sql instead and list it in open.rs MIGRATIONS.

-- A job's [[variant]] label belongs to the campaign that plans it, not to the job: the
-- label never enters the job's id, so two campaigns may share a job under different labels
-- (or one with none). '' for a campaign without variants. The plan writes it.
ALTER TABLE campaign_jobs ADD COLUMN variant TEXT NOT NULL DEFAULT '';

-- Ledgers planned by schema 4 with variants kept the label in the job's parameters.
UPDATE campaign_jobs
   SET variant = COALESCE(
       (SELECT json_extract(j.params_json, '$.variant') FROM jobs j WHERE j.id = campaign_jobs.job_id),
       '');
