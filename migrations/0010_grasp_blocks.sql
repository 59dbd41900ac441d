-- Filter index entries per stored run of grasps instead of per grasp.
--
-- Each grasp row carried seven index entries (the primary key, the candidate key and five
-- id-ordered filter indexes); maintaining them was most of a completion's cost: an
-- `INSERT ... SELECT` of 5 000 records of ~1 kB ran at 52 000 rows/s with all seven and at
-- 164 000 with the primary key alone on a 2-core host. A completion stores grasps of one
-- object, mostly of one part, style and seed, so their filter keys are shared by long runs
-- of rows. Now a completion gives each such run contiguous ids and records the run once in
-- `grasp_blocks`; the filtered pages walk the blocks in id order and read each block's rows
-- by primary key (`crates/store/src/read/grasps.rs`), and the candidate key is checked per
-- block range (`crates/store/src/pg/grasps.rs`).
--
-- Invariant: every id in `[first_id, last_id]` that exists in `grasps` belongs to a row with
-- the block's object, batch, category, part, style and seed, and an `init_index` in
-- `[first_index, last_index]`; the blocks' id ranges are disjoint; every grasp lies in a block.
CREATE TABLE grasp_blocks (
    first_id     bigint NOT NULL,
    last_id      bigint NOT NULL PRIMARY KEY,
    object_id    uuid NOT NULL,
    batch_id     uuid NOT NULL,
    category     text NOT NULL,
    part         text NOT NULL,
    style        text NOT NULL,
    seed         bigint NOT NULL,
    first_index  bigint NOT NULL,
    last_index   bigint NOT NULL,
    CHECK (first_id <= last_id AND first_index <= last_index)
);
-- Keyset walks (`last_id > cursor`) under the block-level filters.
CREATE INDEX grasp_blocks_object_idx ON grasp_blocks (object_id, last_id);
CREATE INDEX grasp_blocks_batch_idx ON grasp_blocks (batch_id, last_id);
CREATE INDEX grasp_blocks_category_idx ON grasp_blocks (category, last_id);
CREATE INDEX grasp_blocks_category_style_idx ON grasp_blocks (category, style, last_id);
CREATE INDEX grasp_blocks_part_style_idx ON grasp_blocks (part, style, last_id);
-- The candidate-key check of an ingestion: blocks of one object, part, style and seed.
CREATE INDEX grasp_blocks_candidate_idx
    ON grasp_blocks (object_id, part, style, seed, first_index);

-- Rebuilds every block from the rows: one block per maximal run of rows (in id order) that
-- share object, batch, category, part, style and seed. The ingestion path keeps the blocks
-- itself; this is for rows written by other means (a bulk load with plain SQL) and for this
-- migration's backfill. It locks out concurrent writers of both tables while it runs and
-- scans the whole table, so it is a maintenance operation. Returns the number of blocks.
CREATE FUNCTION rebuild_grasp_blocks() RETURNS bigint LANGUAGE plpgsql AS $$
DECLARE
    blocks bigint;
BEGIN
    LOCK TABLE grasps, grasp_blocks IN SHARE MODE;
    DELETE FROM grasp_blocks;
    INSERT INTO grasp_blocks (first_id, last_id, object_id, batch_id, category, part, style,
                              seed, first_index, last_index)
    SELECT min(id), max(id), object_id, batch_id, category, part, style, seed,
           min(init_index), max(init_index)
    FROM (SELECT id, object_id, batch_id, category, part, style, seed, init_index,
                 row_number() OVER (ORDER BY id)
                 - row_number() OVER (PARTITION BY object_id, batch_id, category, part, style,
                                                   seed
                                      ORDER BY id) AS run
          FROM grasps) AS runs
    GROUP BY object_id, batch_id, category, part, style, seed, run;
    GET DIAGNOSTICS blocks = ROW_COUNT;
    RETURN blocks;
END
$$;

SELECT rebuild_grasp_blocks();

-- Ids come from a sequence that hands out a base per block: a completion takes one value per
-- block of at most 256 rows and numbers the block's rows from it, so each block's ids are
-- contiguous whatever other completions do meanwhile. A plain `INSERT` that names no id takes
-- one value per row, so such rows are sparse but still unique.
ALTER TABLE grasps ALTER COLUMN id DROP IDENTITY;
CREATE SEQUENCE grasp_ids INCREMENT BY 256 OWNED BY grasps.id;
SELECT setval('grasp_ids', coalesce(max(id), 0) + 1, false) FROM grasps;
ALTER TABLE grasps ALTER COLUMN id SET DEFAULT nextval('grasp_ids');

ALTER TABLE grasps DROP CONSTRAINT grasps_candidate_key;
DROP INDEX grasps_batch_idx;
DROP INDEX grasps_category_idx;
DROP INDEX grasps_category_style_idx;
DROP INDEX grasps_part_style_idx;
DROP INDEX grasps_object_idx;
