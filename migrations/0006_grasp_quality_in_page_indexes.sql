-- Quality filters (`min_q1`, `max_pen_mm`) answered inside the page indexes.
--
-- `GET /v1/grasps?category=…&style=…&min_q1=…` walks (category, style, id) in id order and, with
-- `q1` only in the heap, fetched every row of the category and style to test it: twice the heap
-- rows of the page when half of them pass. With `q1` and `pen_mm` as trailing key columns the
-- b-tree tests both on the index tuple and fetches only the rows it returns (on 1 M grasps:
-- 124 → 73 buffers and 0.18 → 0.11 ms per page of 100). The order is unchanged: `id` is unique,
-- so the trailing columns never reorder entries, and pages stay in id order under equality on
-- the leading columns.
DROP INDEX grasps_category_style_idx;
CREATE INDEX grasps_category_style_idx ON grasps (category, style, id, q1, pen_mm);
DROP INDEX grasps_part_style_idx;
CREATE INDEX grasps_part_style_idx ON grasps (part, style, id, q1, pen_mm);
