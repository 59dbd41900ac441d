-- Grasp records as text instead of jsonb (measured on 5 000-row inserts of ~2.6 kB records, all
-- indexes and ON CONFLICT as in production: about 215 ms as jsonb, 130 ms as json, 85 ms as
-- text, server time).
--
-- Nothing queries into the record: filters, stats and pagination use the typed columns, and
-- reads hand the record on as text. jsonb paid for a full parse, numeric conversion of every
-- float and key reordering on each insert, and returned the record re-serialised rather than as
-- written. The store is the only writer and writes serde_json's output of a `GraspRecord`, so the
-- text is valid JSON by construction; reads now return it byte for byte.
ALTER TABLE grasps ALTER COLUMN record TYPE text USING record::text;
ALTER TABLE grasps ALTER COLUMN record SET COMPRESSION lz4;
