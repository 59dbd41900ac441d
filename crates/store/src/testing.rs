//! A fresh PostgreSQL database per test, dropped at the end.
//!
//! The server comes from `DEXGRASP_TEST_DATABASE_URL` (default
//! `postgres://postgres@127.0.0.1:5432/postgres`); each [`TestDatabase`] creates a database with
//! a random name on it, applies the migrations, and drops it (with `FORCE`) when finished — also
//! when the test panics, from `Drop`.

use std::sync::Arc;

use crate::{PgPool, PgStore, PgStoreConfig, StoreError};

/// Environment variable naming the test server.
pub const TEST_DATABASE_URL_VAR: &str = "DEXGRASP_TEST_DATABASE_URL";

/// Used when [`TEST_DATABASE_URL_VAR`] is unset.
pub const DEFAULT_TEST_DATABASE_URL: &str = "postgres://postgres@127.0.0.1:5432/postgres";

/// A migrated database of its own for one test.
#[derive(Debug)]
pub struct TestDatabase {
    pool: PgPool,
    name: String,
    url: String,
    admin_url: String,
    dropped: bool,
}

/// `url` with its database name replaced by `name` (query parameters kept).
fn with_database(url: &str, name: &str) -> Result<String, StoreError> {
    let (base, query) = match url.split_once('?') {
        Some((b, q)) => (b, Some(q)),
        None => (url, None),
    };
    let scheme_end = base.find("://").map(|i| i + 3).ok_or_else(|| {
        StoreError::InvalidInput(format!(
            "`{url}` is not a PostgreSQL URL (hint: postgres://user@host:port/db)"
        ))
    })?;
    let host_part = &base[scheme_end..];
    let server = match host_part.find('/') {
        Some(i) => &base[..scheme_end + i],
        None => base,
    };
    Ok(match query {
        Some(q) => format!("{server}/{name}?{q}"),
        None => format!("{server}/{name}"),
    })
}

impl TestDatabase {
    /// Creates and migrates a fresh database with a pool of at most `max_connections`.
    pub async fn create(max_connections: u32) -> Result<Self, StoreError> {
        let admin_url = std::env::var(TEST_DATABASE_URL_VAR)
            .unwrap_or_else(|_| DEFAULT_TEST_DATABASE_URL.to_owned());
        let name = format!("dexgrasp_test_{}", uuid::Uuid::new_v4().simple());
        let admin = crate::connect(&admin_url, 1).await?;
        sqlx::query(&format!("CREATE DATABASE {name}")).execute(&admin).await?;
        admin.close().await;
        let url = with_database(&admin_url, &name)?;
        let pool = crate::connect(&url, max_connections).await?;
        crate::migrate(&pool).await?;
        Ok(Self { pool, name, url, admin_url, dropped: false })
    }

    /// The pool on the fresh database.
    pub fn pool(&self) -> &PgPool {
        &self.pool
    }

    /// The fresh database's URL (for processes spawned by the test).
    pub fn url(&self) -> &str {
        &self.url
    }

    /// Closes the pool and drops the database.
    pub async fn drop_database(mut self) -> Result<(), StoreError> {
        self.dropped = true;
        self.pool.close().await;
        let admin = crate::connect(&self.admin_url, 1).await?;
        sqlx::query(&format!("DROP DATABASE IF EXISTS {} WITH (FORCE)", self.name))
            .execute(&admin)
            .await?;
        admin.close().await;
        Ok(())
    }
}

impl Drop for TestDatabase {
    fn drop(&mut self) {
        if self.dropped {
            return;
        }
        // Reached when a test panicked before `drop_database`: drop from a thread of its own,
        // since the test's runtime may be shutting down.
        let admin_url = self.admin_url.clone();
        let name = self.name.clone();
        let dropper = std::thread::spawn(move || {
            let Ok(runtime) = tokio::runtime::Builder::new_current_thread().enable_all().build()
            else {
                return;
            };
            runtime.block_on(async move {
                if let Ok(admin) = crate::connect(&admin_url, 1).await {
                    let sql = format!("DROP DATABASE IF EXISTS {name} WITH (FORCE)");
                    if let Err(e) = sqlx::query(&sql).execute(&admin).await {
                        tracing::warn!(database = %name, error = %e, "test database not dropped");
                    }
                    admin.close().await;
                }
            });
        });
        let _ = dropper.join();
    }
}

/// What the store and coordinator benchmarks start from: a two-worker tokio runtime (this
/// machine's two cores), a fresh test database whose pool holds `max_connections`, and a
/// [`PgStore`] on it with the default settings; prints the server settings ingestion depends on
/// (version, `shared_buffers`, `wal_buffers`). Panics with a hint when the server is down.
pub fn bench_store(max_connections: u32) -> (tokio::runtime::Runtime, TestDatabase, Arc<PgStore>) {
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .expect("runtime");
    let db = runtime
        .block_on(TestDatabase::create(max_connections))
        .expect("test database (hint: is PostgreSQL running?)");
    let store = Arc::new(PgStore::new(db.pool().clone(), PgStoreConfig::default()));
    // The server settings the ingestion figures depend on most, printed with them.
    let settings: Result<Vec<(String, String)>, _> = runtime.block_on(
        sqlx::query_as(
            "SELECT name, current_setting(name) FROM pg_settings \
             WHERE name IN ('server_version', 'shared_buffers', 'wal_buffers') ORDER BY name",
        )
        .fetch_all(db.pool()),
    );
    if let Ok(settings) = settings {
        let shown: Vec<String> = settings.iter().map(|(n, v)| format!("{n} = {v}")).collect();
        eprintln!("PostgreSQL: {}", shown.join(", "));
    }
    (runtime, db, store)
}

#[cfg(test)]
mod tests {
    use super::with_database;

    #[test]
    fn database_name_is_replaced_and_query_kept() {
        assert_eq!(
            with_database("postgres://u@h:5432/postgres", "t1").ok().as_deref(),
            Some("postgres://u@h:5432/t1")
        );
        assert_eq!(
            with_database("postgres://u@h:5432/postgres?sslmode=disable", "t1").ok().as_deref(),
            Some("postgres://u@h:5432/t1?sslmode=disable")
        );
        assert_eq!(
            with_database("postgres://u@h", "t1").ok().as_deref(),
            Some("postgres://u@h/t1")
        );
        assert!(with_database("not a url", "t1").is_err());
    }
}
