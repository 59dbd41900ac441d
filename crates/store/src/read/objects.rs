//! Objects by batch and category, in id order, one keyset page at a time. (One object with its
//! parts is [`Store::object`](crate::Store::object).)

use chrono::{DateTime, Utc};
use sqlx::{PgPool, Postgres, QueryBuilder, Row};
use uuid::Uuid;

use super::capped;
use crate::StoreError;

/// Which objects to list.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ObjectFilter {
    /// Objects of this batch.
    pub batch_id: Option<Uuid>,
    /// Objects of this category.
    pub category: Option<String>,
}

/// One line of an object listing.
#[derive(Debug, Clone, PartialEq)]
pub struct ObjectSummary {
    /// Id (the keyset cursor).
    pub id: Uuid,
    /// Batch.
    pub batch_id: Uuid,
    /// Name within the batch.
    pub name: String,
    /// Category.
    pub category: String,
    /// Parts known so far (from upload or from the prepare job).
    pub parts: i64,
    /// Grasps stored for it.
    pub grasps: i64,
    /// When the prepare job finished, if it has.
    pub prepared_at: Option<DateTime<Utc>>,
    /// Upload time.
    pub created_at: DateTime<Utc>,
}

/// Up to `limit` objects matching `filter` with `id > after`, in id order.
pub async fn object_page(
    pool: &PgPool,
    filter: &ObjectFilter,
    after: Option<Uuid>,
    limit: u32,
) -> Result<Vec<ObjectSummary>, StoreError> {
    let mut query = QueryBuilder::<Postgres>::new(
        "SELECT o.id, o.batch_id, o.name, o.category, o.prepared_at, o.created_at, \
         (SELECT count(*) FROM parts p WHERE p.object_id = o.id) AS parts, \
         (SELECT coalesce(sum(t.grasps), 0)::bigint FROM grasp_totals t WHERE t.object_id = o.id) \
            AS grasps \
         FROM objects o WHERE true",
    );
    if let Some(batch) = filter.batch_id {
        query.push(" AND o.batch_id = ").push_bind(batch);
    }
    if let Some(category) = &filter.category {
        query.push(" AND o.category = ").push_bind(category.clone());
    }
    if let Some(after) = after {
        query.push(" AND o.id > ").push_bind(after);
    }
    query.push(" ORDER BY o.id LIMIT ").push_bind(capped(limit));
    let rows = query.build().fetch_all(pool).await?;
    rows.iter()
        .map(|row| {
            Ok(ObjectSummary {
                id: row.try_get("id")?,
                batch_id: row.try_get("batch_id")?,
                name: row.try_get("name")?,
                category: row.try_get("category")?,
                parts: row.try_get("parts")?,
                grasps: row.try_get("grasps")?,
                prepared_at: row.try_get("prepared_at")?,
                created_at: row.try_get("created_at")?,
            })
        })
        .collect()
}
