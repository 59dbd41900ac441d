//! The tests every [`Store`] backend must pass, in the manner of quickwit's
//! `metastore_test_suite!`: each test is a public async function taking the store, and
//! [`store_test_suite!`](crate::store_test_suite) turns them into `#[tokio::test]`s for a backend.
//!
//! A backend's factory returns a [`Backend`] on empty, migrated storage whose retry policy is
//! [`RETRY_POLICY`] (the backoff tests check delays against it).
//!
//! ```text
//! async fn postgres() -> dexgrasp_store::test_suite::Backend { /* fresh database */ }
//! dexgrasp_store::store_test_suite!(postgres);
//! ```

mod batches;
mod concurrency;
mod fairness;
pub mod fixtures;
mod lifecycle;
mod results;
mod retries;

use std::future::Future;
use std::pin::Pin;
use std::sync::Arc;
use std::time::Duration;

use crate::{RetryPolicy, Store};

pub use batches::*;
pub use concurrency::*;
pub use fairness::*;
pub use lifecycle::*;
pub use results::*;
pub use retries::*;

/// The retry policy backends under test must use: short, so that backoff tests wait little, and
/// without jitter below half the nominal delay.
pub const RETRY_POLICY: RetryPolicy =
    RetryPolicy { base: Duration::from_millis(300), max: Duration::from_secs(2), jitter: 0.5 };

/// A store under test and what cleans it up.
pub struct Backend {
    /// The store, on empty storage.
    pub store: Arc<dyn Store>,
    teardown: Pin<Box<dyn Future<Output = ()> + Send>>,
}

impl Backend {
    /// A backend whose storage `teardown` removes.
    pub fn new(store: Arc<dyn Store>, teardown: impl Future<Output = ()> + Send + 'static) -> Self {
        Self { store, teardown: Box::pin(teardown) }
    }

    /// Removes the storage.
    pub async fn teardown(self) {
        drop(self.store);
        self.teardown.await;
    }
}

/// Expands to one `#[tokio::test]` per shared test, each on a fresh backend from `$factory`
/// (an `async fn() -> Backend`).
#[macro_export]
macro_rules! store_test_suite {
    ($factory:path) => {
        $crate::__store_test_cases!($factory;
            create_batch_stores_everything,
            create_batch_is_all_or_nothing,
            artifact_put_is_idempotent,
            cancel_batch_stops_queued_and_tells_running,
            claim_leases_and_bumps_attempt,
            heartbeat_renews_only_the_current_attempt,
            completion_is_fenced_and_idempotent,
            stale_attempt_after_rescue_changes_nothing,
            release_makes_the_job_available_at_once,
            dag_expansion_is_idempotent,
            retryable_failure_backs_off_then_dies,
            non_retryable_failure_is_dead_at_once_and_requeue_revives,
            expired_leases_are_rescued_then_dead,
            small_batch_is_not_starved,
            priority_and_kind_filter_claims,
            concurrent_claimers_never_share_a_job,
            concurrent_completions_expand_once,
            grasp_ingestion_is_idempotent,
            yields_accumulate_across_shards,
            prepare_completion_records_the_object,
            queue_stats_reflect_the_jobs,
        );
    };
}

/// Implementation detail of [`store_test_suite!`].
#[doc(hidden)]
#[macro_export]
macro_rules! __store_test_cases {
    ($factory:path; $($name:ident),* $(,)?) => {
        $(
            #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
            async fn $name() {
                let backend = $factory().await;
                $crate::test_suite::$name(backend.store.clone()).await;
                backend.teardown().await;
            }
        )*
    };
}
