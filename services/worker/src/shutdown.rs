//! The two-step stop signal: drain, then force.

use tokio::sync::watch;

/// Stop levels, shared between whoever receives the signals and the worker.
#[derive(Debug, Clone)]
pub struct Shutdown {
    level: watch::Sender<u8>,
}

impl Default for Shutdown {
    fn default() -> Self {
        Self::new()
    }
}

impl Shutdown {
    /// Running.
    pub fn new() -> Self {
        Self { level: watch::channel(0).0 }
    }

    /// Stop leasing, finish within the grace period, release the rest.
    pub fn drain(&self) {
        self.level.send_if_modified(|l| {
            let was = *l;
            *l = (*l).max(1);
            was != *l
        });
    }

    /// Stop now.
    pub fn force(&self) {
        self.level.send_replace(2);
    }

    /// Drains on the first call, forces on the next (what a signal handler calls).
    pub fn escalate(&self) {
        if self.is_draining() {
            self.force();
        } else {
            self.drain();
        }
    }

    /// Whether a drain (or force) was asked for.
    pub fn is_draining(&self) -> bool {
        *self.level.borrow() >= 1
    }

    /// Whether a forced stop was asked for.
    pub fn is_forced(&self) -> bool {
        *self.level.borrow() >= 2
    }

    /// Completes once the level reaches `level`.
    pub(crate) async fn reached(&self, level: u8) {
        let mut rx = self.level.subscribe();
        let _ = rx.wait_for(|l| *l >= level).await;
    }
}

/// Completes on SIGINT or (on Unix) SIGTERM.
pub async fn wait_for_signal() {
    #[cfg(unix)]
    {
        use tokio::signal::unix::{signal, SignalKind};
        if let Ok(mut term) = signal(SignalKind::terminate()) {
            tokio::select! {
                _ = tokio::signal::ctrl_c() => {}
                _ = term.recv() => {}
            }
            return;
        }
    }
    let _ = tokio::signal::ctrl_c().await;
}
