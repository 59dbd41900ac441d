-- Faster bulk grasp ingestion (measured on 5 000-row completions: about 2-3x less server time).
--
-- 1. Records are ~3 kB of jsonb, so every row is TOAST-compressed; lz4 compresses several times
--    faster than the default pglz at a similar ratio on this JSON.
ALTER TABLE grasps ALTER COLUMN record SET COMPRESSION lz4;

-- 2. Foreign keys on `grasps` cost a trigger call per inserted row per key. Grasp rows are only
--    ever written by the store inside the completion transaction of the job that produced them,
--    with that job's own object and batch ids (the job row is locked by the completion fence), so
--    the references hold by construction. Nothing deletes batches, objects or jobs today; a
--    future delete must remove their grasps explicitly.
ALTER TABLE grasps
    DROP CONSTRAINT grasps_object_id_fkey,
    DROP CONSTRAINT grasps_batch_id_fkey,
    DROP CONSTRAINT grasps_job_id_fkey;
