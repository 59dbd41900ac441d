-- Grasp records stored packed (`crates/store/src/packed.rs`) instead of as JSON text.
--
-- A validated record is 2.6-3.3 kB of JSON, most of it the names and decimal digits of three
-- 22-joint maps; packed (IEEE-754 floats, dictionary keys as mask bits) it is ~1 kB and decodes
-- back to an equal record, so the JSON served is byte for byte what the record serialises to.
-- Measured on 200 000 whole validated records (3.2 kB as JSON) on a 2-core host: 4 097 bytes of
-- table per grasp as text, 1 366 packed (at DexGraspNet's 170 M grasps, ~700 GB against
-- ~230 GB), bulk inserts 1.8x faster and completions 1.3-1.6x more rows per second. Reads pay
-- for formatting the floats again (~5-7 us per served record).
--
-- New rows carry `packed` and leave `record` NULL; rows stored before this migration keep their
-- text and are read as before, so the upgrade rewrites nothing (dropping NOT NULL and adding a
-- nullable column only change the catalog). The constraint is NOT VALID so that adding it does
-- not scan the table: the rows it would check all have `record` (it was NOT NULL), and every
-- new row is checked.
ALTER TABLE grasps ALTER COLUMN record DROP NOT NULL;
ALTER TABLE grasps ADD COLUMN packed bytea;
ALTER TABLE grasps ADD CONSTRAINT grasps_record_present
    CHECK (packed IS NOT NULL OR record IS NOT NULL) NOT VALID;
