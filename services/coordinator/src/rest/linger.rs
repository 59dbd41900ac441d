//! Lingering request bodies: a request answered before its body was read (a wrong token, a
//! declared size over the limit, a busy upload slot, a malformed manifest) keeps receiving and
//! discarding the rest of that body in the background, for a bounded number of bytes and time.
//!
//! Without it the server closes the connection as soon as it has answered, while the client is
//! still sending: the client's next write fails with a broken pipe (or, with unread data in the
//! server's socket, the kernel resets the connection) and the client reports a network error
//! instead of the answer it was sent. Reading on after the answer lets the client see that answer
//! and stop sending on its own; what is received is dropped chunk by chunk, never kept.

use std::pin::Pin;
use std::task::{Context, Poll};
use std::time::Duration;

use axum::body::{Body, BodyDataStream, Bytes, HttpBody as _};
use axum::extract::Request;
use futures::{Stream, StreamExt as _};

/// How long an answered request's body is read on at most.
pub const LINGER: Duration = Duration::from_secs(30);

/// Wraps `request`'s body so that, dropped before its end, the rest is read and discarded in
/// the background: at most `budget` bytes, for at most [`LINGER`].
/// A body known to be empty (a GET's) is left as it is: nothing could be unread.
pub fn lingering(request: Request, budget: u64) -> Request {
    request.map(|body| {
        if body.is_end_stream() {
            return body;
        }
        Body::from_stream(Lingering { inner: Some(body.into_data_stream()), budget })
    })
}

/// A request body that lingers when dropped unfinished.
struct Lingering {
    /// `None` once the body ended (or failed): nothing is left to read.
    inner: Option<BodyDataStream>,
    /// Bytes the background read may still discard.
    budget: u64,
}

impl Stream for Lingering {
    type Item = Result<Bytes, axum::Error>;

    fn poll_next(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<Option<Self::Item>> {
        let Some(inner) = self.inner.as_mut() else {
            return Poll::Ready(None);
        };
        let next = inner.poll_next_unpin(cx);
        if matches!(next, Poll::Ready(None) | Poll::Ready(Some(Err(_)))) {
            self.inner = None;
        }
        next
    }
}

impl Drop for Lingering {
    fn drop(&mut self) {
        let Some(rest) = self.inner.take() else {
            return;
        };
        // Dropped outside a runtime (not on a served connection) there is no peer to wait for.
        if let Ok(runtime) = tokio::runtime::Handle::try_current() {
            runtime.spawn(discard(rest, self.budget));
        }
    }
}

/// Reads and drops `rest` until it ends, fails, exceeds `budget` bytes or [`LINGER`] passes;
/// dropping it then lets the connection close.
async fn discard(mut rest: BodyDataStream, budget: u64) {
    let read = async {
        let mut left = budget;
        while let Some(Ok(chunk)) = rest.next().await {
            left = left.saturating_sub(chunk.len() as u64);
            if left == 0 {
                break;
            }
        }
    };
    let _ = tokio::time::timeout(LINGER, read).await;
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicUsize, Ordering};
    use std::sync::Arc;

    /// A body of `chunks` chunks of 1 KiB that counts the chunks read from it.
    fn counted(chunks: usize, read: Arc<AtomicUsize>) -> Request {
        let stream = futures::stream::iter(0..chunks).map(move |_| {
            read.fetch_add(1, Ordering::SeqCst);
            Ok::<_, std::io::Error>(Bytes::from(vec![0u8; 1024]))
        });
        Request::new(Body::from_stream(stream))
    }

    async fn settle(read: &AtomicUsize) -> usize {
        for _ in 0..100 {
            tokio::task::yield_now().await;
        }
        read.load(Ordering::SeqCst)
    }

    #[tokio::test]
    async fn an_unread_body_is_read_to_its_end_after_it_is_dropped() {
        let read = Arc::new(AtomicUsize::new(0));
        drop(lingering(counted(50, read.clone()), u64::MAX));
        assert_eq!(settle(&read).await, 50);
    }

    #[tokio::test]
    async fn the_background_read_stops_at_its_budget() {
        let read = Arc::new(AtomicUsize::new(0));
        drop(lingering(counted(50, read.clone()), 10 * 1024));
        assert_eq!(settle(&read).await, 10);
    }

    #[tokio::test(start_paused = true)]
    async fn a_body_that_never_ends_is_let_go_after_the_linger_time() {
        /// Pending forever; records when it is dropped.
        struct Stalled(Arc<AtomicUsize>);
        impl Stream for Stalled {
            type Item = Result<Bytes, std::io::Error>;
            fn poll_next(self: Pin<&mut Self>, _: &mut Context<'_>) -> Poll<Option<Self::Item>> {
                Poll::Pending
            }
        }
        impl Drop for Stalled {
            fn drop(&mut self) {
                self.0.fetch_add(1, Ordering::SeqCst);
            }
        }
        let dropped = Arc::new(AtomicUsize::new(0));
        let request = Request::new(Body::from_stream(Stalled(dropped.clone())));
        drop(lingering(request, u64::MAX));
        tokio::time::sleep(LINGER - Duration::from_secs(1)).await;
        assert_eq!(settle(&dropped).await, 0, "still read within the linger time");
        tokio::time::sleep(Duration::from_secs(2)).await;
        assert_eq!(settle(&dropped).await, 1, "let go after it");
    }

    #[tokio::test]
    async fn a_body_read_to_its_end_is_the_same_body() {
        let read = Arc::new(AtomicUsize::new(0));
        let body = lingering(counted(5, read.clone()), u64::MAX).into_body();
        let bytes = axum::body::to_bytes(body, usize::MAX).await.unwrap();
        assert_eq!(bytes.len(), 5 * 1024);
        assert_eq!(settle(&read).await, 5);
    }
}
