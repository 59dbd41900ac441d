-- `GET /v1/grasps?category=…&style=…` pages in id order: with only (category, id) a filter whose
-- style matches few or none of a category's rows walked the whole category (6 s per page on
-- 1 M grasps when the selection was empty). (category, style, id) bounds the walk to the
-- matching rows; category-only filters keep using (category, id).
CREATE INDEX grasps_category_style_idx ON grasps (category, style, id);
