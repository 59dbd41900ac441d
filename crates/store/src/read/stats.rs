//! The dataset table of DexGraspNet 3.0 / DexVLG (objects, parts, grasps per style, mean
//! penetration, self-penetration, Q1, and yield), for the whole dataset or one batch.

use sqlx::{PgPool, Row};
use uuid::Uuid;

use crate::StoreError;

/// Figures of one grasp style.
#[derive(Debug, Clone, PartialEq)]
pub struct StyleStats {
    /// Style (`wrap`, `pinch`).
    pub style: String,
    /// Grasps stored.
    pub grasps: i64,
    /// Mean penetration depth over the stored grasps, millimetres (`None` without grasps).
    pub mean_pen_mm: Option<f64>,
    /// Mean self-penetration depth, millimetres.
    pub mean_spen_mm: Option<f64>,
    /// Mean Ferrari–Canny ε (Q1), dimensionless.
    pub mean_q1: Option<f64>,
    /// Candidates validated (from the yield counters).
    pub candidates: i64,
    /// Candidates that passed validation.
    pub valid_candidates: i64,
    /// `valid_candidates / candidates` (`None` when nothing was validated).
    pub yield_ratio: Option<f64>,
}

/// The dataset table.
#[derive(Debug, Clone, PartialEq)]
pub struct DatasetStats {
    /// The batch the figures are restricted to, if any.
    pub batch_id: Option<Uuid>,
    /// Objects.
    pub objects: i64,
    /// Object categories.
    pub categories: i64,
    /// Parts of those objects.
    pub parts: i64,
    /// Grasps, all styles.
    pub grasps: i64,
    /// Per style, in style order (every style that has grasps or validated candidates).
    pub styles: Vec<StyleStats>,
}

/// Computes the table. Means are over the stored grasp rows (`pen_mm`, `spen_mm`, `q1` columns),
/// from the running totals the completions keep (`grasp_totals`), so the cost does not grow
/// with the number of grasps; yield comes from the per part/style counters the validation jobs
/// add to.
pub async fn dataset_stats(pool: &PgPool, batch: Option<Uuid>) -> Result<DatasetStats, StoreError> {
    // Two statements per shape rather than `$1 IS NULL OR batch_id = $1`: a generic plan of that
    // predicate cannot use the batch indexes, so a batch's table would cost the whole dataset's.
    let scope = |column: &str| match batch {
        Some(_) => format!("WHERE {column} = $1"),
        None => String::new(),
    };
    let totals_sql = format!(
        "SELECT \
           (SELECT count(*) FROM objects {objects}) AS objects, \
           (SELECT count(DISTINCT category) FROM objects {objects}) AS categories, \
           (SELECT count(*) FROM parts p JOIN objects o ON o.id = p.object_id {joined}) AS parts",
        objects = scope("batch_id"),
        joined = scope("o.batch_id"),
    );
    let scoped = |sql| {
        let query = sqlx::query(sql);
        match batch {
            Some(batch) => query.bind(batch),
            None => query,
        }
    };
    let totals = scoped(&totals_sql).fetch_one(pool).await?;

    let styles_sql = format!(
        "WITH g AS ( \
            SELECT style, sum(grasps)::bigint AS grasps, \
                   sum(pen_sum) / nullif(sum(pen_n), 0) AS pen, \
                   sum(spen_sum) / nullif(sum(spen_n), 0) AS spen, \
                   sum(q1_sum) / nullif(sum(q1_n), 0) AS q1 \
            FROM grasp_totals {scope} GROUP BY style), \
         y AS ( \
            SELECT style, sum(candidates)::bigint AS candidates, sum(valid)::bigint AS valid \
            FROM part_yields {scope} GROUP BY style) \
         SELECT coalesce(g.style, y.style) AS style, coalesce(g.grasps, 0) AS grasps, \
                g.pen, g.spen, g.q1, coalesce(y.candidates, 0) AS candidates, \
                coalesce(y.valid, 0) AS valid \
         FROM g FULL OUTER JOIN y ON g.style = y.style ORDER BY 1",
        scope = scope("batch_id"),
    );
    let style_rows = scoped(&styles_sql).fetch_all(pool).await?;

    let mut styles = Vec::with_capacity(style_rows.len());
    for row in &style_rows {
        let candidates: i64 = row.try_get("candidates")?;
        let valid: i64 = row.try_get("valid")?;
        styles.push(StyleStats {
            style: row.try_get("style")?,
            grasps: row.try_get("grasps")?,
            mean_pen_mm: row.try_get("pen")?,
            mean_spen_mm: row.try_get("spen")?,
            mean_q1: row.try_get("q1")?,
            candidates,
            valid_candidates: valid,
            yield_ratio: (candidates > 0).then(|| valid as f64 / candidates as f64),
        });
    }
    Ok(DatasetStats {
        batch_id: batch,
        objects: totals.try_get("objects")?,
        categories: totals.try_get("categories")?,
        parts: totals.try_get("parts")?,
        grasps: styles.iter().map(|s| s.grasps).sum(),
        styles,
    })
}
