-- Running totals of the stored grasps per object, part and style, kept by the completions that
-- insert them, so the dataset table (`GET /v1/stats`) reads these rows instead of aggregating
-- every grasp row: on 1 M validated grasps that aggregate read ~2.7 GB of heap per request,
-- and a DexGraspNet-sized dataset (170 M grasps) would take minutes.
--
-- Counts and sums, not means: `pen_n` counts the grasps with a penetration (records without a
-- validation have none), so the mean is `pen_sum / pen_n` as `avg(pen_mm)` would give. Rows are
-- keyed like `part_yields` (one per object, part and style), so completions of different objects
-- never wait on each other's totals.
CREATE TABLE grasp_totals (
    object_id  uuid NOT NULL,
    batch_id   uuid NOT NULL,
    part       text NOT NULL,
    style      text NOT NULL,
    grasps     bigint NOT NULL DEFAULT 0 CHECK (grasps >= 0),
    pen_n      bigint NOT NULL DEFAULT 0,
    pen_sum    double precision NOT NULL DEFAULT 0,
    spen_n     bigint NOT NULL DEFAULT 0,
    spen_sum   double precision NOT NULL DEFAULT 0,
    q1_n       bigint NOT NULL DEFAULT 0,
    q1_sum     double precision NOT NULL DEFAULT 0,
    PRIMARY KEY (object_id, part, style)
);
CREATE INDEX grasp_totals_batch_idx ON grasp_totals (batch_id);

-- The grasps stored before this migration.
INSERT INTO grasp_totals (object_id, batch_id, part, style, grasps, pen_n, pen_sum, spen_n,
                          spen_sum, q1_n, q1_sum)
SELECT object_id, min(batch_id::text)::uuid, part, style, count(*),
       count(pen_mm), coalesce(sum(pen_mm), 0), count(spen_mm), coalesce(sum(spen_mm), 0),
       count(q1), coalesce(sum(q1), 0)
FROM grasps
GROUP BY object_id, part, style;
