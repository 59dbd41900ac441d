//! Whether the database carries every migration this build knows (for readiness checks).

use sqlx::PgPool;

use crate::StoreError;

/// Versions of [`MIGRATOR`](crate::MIGRATOR) not (successfully) applied to the database; empty
/// when the schema is current. An unreachable or never-migrated database is an error.
pub async fn pending_migrations(pool: &PgPool) -> Result<Vec<i64>, StoreError> {
    let applied: Vec<i64> =
        sqlx::query_scalar("SELECT version FROM _sqlx_migrations WHERE success ORDER BY version")
            .fetch_all(pool)
            .await?;
    Ok(crate::MIGRATOR.iter().map(|m| m.version).filter(|v| !applied.contains(v)).collect())
}
