-- Contact-finger filters are tested on the id-ordered scans, not answered by a GIN index; the
-- object filter gets an id-ordered index of its own.
--
-- Grasp pages are keyset pages in id order (`… AND id > cursor ORDER BY id LIMIT n`), read on
-- a pool that plans generically (`dexgrasp_store::connect_reads`). A generic plan cannot see
-- which fingers are asked for, so it takes PostgreSQL's default containment selectivity (0.5 %)
-- and, with the GIN index on `contact_fingers`, chose a bitmap scan of every matching row
-- followed by a sort for the page. Nearly every grasp has a thumb and an index finger: on 1 M
-- grasps `category = 'mug' AND contact_fingers @> '{thumb,index}'` read 250 000 rows to return
-- 100 (1.2 s per page); on 50 000 grasps `@> '{thumb}'`, `@> '{little}'` and the mug query took
-- 83, 38 and 43 ms, and 0.9, 0.3 and 0.6 ms without the index, walking an id-ordered index and
-- testing the fingers on each row. A finger filter that matches few grasps walks further along
-- that index, as every other filter without an index of its own does.
-- (`crates/store/tests/postgres.rs::every_filtered_page_is_read_in_id_order` checks the plans.)
--
-- Ingestion: the store's benchmark (`grasp_ingest`, 5 000 validated records per completion)
-- showed no difference beyond its noise with or without the index.
DROP INDEX IF EXISTS grasps_fingers_idx;

-- The read pool plans without sorts (`dexgrasp_store::connect_reads`), so an object's grasps
-- are paged from this index in id order rather than collected through the candidate key and
-- sorted (or, without it, found by walking the whole table in id order).
CREATE INDEX grasps_object_idx ON grasps (object_id, id);

-- The same for the other keyset reads under a filter: a batch's objects, and a batch's dead jobs
-- (the failures its progress lists), which a plan without sorts would otherwise find by walking
-- every object or job in id order.
CREATE INDEX objects_batch_idx ON objects (batch_id, id);
CREATE INDEX jobs_dead_idx ON jobs (batch_id, id) WHERE state = 'dead';
