//! The store's error type. SQLSTATE codes are translated here, so callers see what happened
//! (conflict, bad reference, unavailable database) rather than driver details.

/// Errors of every store operation.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    /// The request itself is wrong (bad digest, out-of-range seed, unknown reference).
    #[error("invalid input: {0}")]
    InvalidInput(String),
    /// A uniqueness rule was broken (e.g. a batch or object id that exists).
    #[error("conflict: {0}")]
    Conflict(String),
    /// The thing asked for does not exist.
    #[error("{what} `{id}` not found")]
    NotFound {
        /// Kind of thing (`batch`, `job`, `artifact`).
        what: &'static str,
        /// Its id as text.
        id: String,
    },
    /// The database could not be reached or refused for now; retrying later may succeed.
    #[error(
        "database unavailable: {0} (hint: check that PostgreSQL is running and the URL is right)"
    )]
    Unavailable(String),
    /// A concurrent transaction won; the operation can be retried.
    #[error("transaction conflict, retry: {0}")]
    Retry(String),
    /// Stored data the store cannot read back (a bug or a manual edit).
    #[error("corrupt stored data: {0}")]
    Corrupt(String),
    /// Applying the migrations failed. (The migrator's error is in the message and not also
    /// the `source()`, so that a printed error chain names it once.)
    #[error("migration failed: {0} (hint: the database may hold a schema from a newer release)")]
    Migrate(sqlx::migrate::MigrateError),
    /// Any other database error.
    #[error("database error: {0}")]
    Database(sqlx::Error),
}

impl StoreError {
    /// Whether the same call may succeed if repeated later.
    pub fn is_transient(&self) -> bool {
        matches!(self, Self::Unavailable(_) | Self::Retry(_))
    }
}

impl From<sqlx::migrate::MigrateError> for StoreError {
    fn from(err: sqlx::migrate::MigrateError) -> Self {
        Self::Migrate(err)
    }
}

impl From<dexgrasp_format::packed::PackError> for StoreError {
    fn from(err: dexgrasp_format::packed::PackError) -> Self {
        use dexgrasp_format::packed::PackError;
        match err {
            PackError::Corrupt(message) => Self::Corrupt(message),
            PackError::Unpackable(message) => Self::InvalidInput(message),
        }
    }
}

impl From<sqlx::Error> for StoreError {
    fn from(err: sqlx::Error) -> Self {
        match &err {
            sqlx::Error::Database(db) => {
                let code = db.code().map(|c| c.into_owned()).unwrap_or_default();
                let message = db.message().to_owned();
                match code.as_str() {
                    // unique_violation
                    "23505" => Self::Conflict(message),
                    // foreign_key_violation, check_violation, not_null_violation
                    "23503" => Self::InvalidInput(format!(
                        "{message} (hint: every referenced artifact, batch or object must exist)"
                    )),
                    "23514" | "23502" | "22P02" | "22003" => Self::InvalidInput(message),
                    // character_not_in_repertoire, untranslatable_character: text or jsonb
                    // carrying a NUL character (U+0000), which neither can hold
                    "22021" | "22P05" => Self::InvalidInput(format!(
                        "{message} (hint: names, captions and configurations may not contain \
                         NUL characters)"
                    )),
                    // serialization_failure, deadlock_detected
                    "40001" | "40P01" => Self::Retry(message),
                    // admin_shutdown, crash_shutdown, cannot_connect_now, too_many_connections
                    "57P01" | "57P02" | "57P03" | "53300" => Self::Unavailable(message),
                    _ => Self::Database(err),
                }
            }
            sqlx::Error::Io(_)
            | sqlx::Error::PoolTimedOut
            | sqlx::Error::PoolClosed
            | sqlx::Error::Tls(_) => Self::Unavailable(err.to_string()),
            _ => Self::Database(err),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_failed_migration_names_its_cause_once() {
        let cause = sqlx::migrate::MigrateError::VersionMissing(3);
        let text = cause.to_string();
        let err = StoreError::from(cause);
        assert!(matches!(err, StoreError::Migrate(_)));
        assert!(err.to_string().contains(&text), "{err}");
        // A printed chain (`{:#}`) appends every source: none, so the cause appears once.
        assert!(std::error::Error::source(&err).is_none());
    }
}
