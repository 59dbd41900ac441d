//! The REST API's listener: `TCP_NODELAY` on every connection, a cap on open connections and a
//! send timeout.
//!
//! A response is held in memory until its client has taken it, and the request limit
//! (`RestConfig::max_concurrent_requests`) ends when the response starts. Without these two
//! bounds, clients that ask and then never read (or read a byte a minute) would each keep a
//! page, an export chunk or a mesh in memory, as many as they open connections:
//! - at most `RestConfig::max_connections` connections are open at once; further ones wait in
//!   the kernel's accept queue until one closes;
//! - a connection whose client takes none of what is sent for `RestConfig::send_timeout` is
//!   closed (a timeout on progress, not on the whole transfer: a long export to a client that
//!   keeps reading is never cut).
//!
//! Nagle's algorithm is turned off (axum leaves it on), so the tail of a response does not wait
//! for the client's acknowledgement of its head.

use std::io;
use std::net::SocketAddr;
use std::pin::Pin;
use std::sync::Arc;
use std::task::{Context, Poll};
use std::time::Duration;

use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::{OwnedSemaphorePermit, Semaphore};
use tokio_io_timeout::TimeoutStream;

use super::config::RestConfig;

/// A TCP listener serving the REST API within `config`'s connection cap and send timeout.
pub struct RestListener {
    inner: TcpListener,
    places: Arc<Semaphore>,
    send_timeout: Duration,
}

impl RestListener {
    /// Serves `listener` with `config.max_connections` and `config.send_timeout`.
    pub fn new(listener: TcpListener, config: &RestConfig) -> Self {
        Self {
            inner: listener,
            places: Arc::new(Semaphore::new(config.max_connections.max(1))),
            send_timeout: config.send_timeout,
        }
    }
}

impl axum::serve::Listener for RestListener {
    type Io = Connection;
    type Addr = SocketAddr;

    async fn accept(&mut self) -> (Connection, SocketAddr) {
        // A place first: beyond the cap, new connections wait unaccepted.
        let place = match self.places.clone().acquire_owned().await {
            Ok(place) => place,
            Err(_) => unreachable!("the listener's semaphore is never closed"),
        };
        // axum's accept, which logs and retries failed accepts (e.g. out of file descriptors).
        let (tcp, address) = axum::serve::Listener::accept(&mut self.inner).await;
        if let Err(err) = tcp.set_nodelay(true) {
            tracing::debug!(%err, "cannot set TCP_NODELAY on a REST connection");
        }
        let mut io = TimeoutStream::new(tcp);
        io.set_write_timeout(Some(self.send_timeout));
        (Connection { io: Box::pin(io), _place: place }, address)
    }

    fn local_addr(&self) -> io::Result<SocketAddr> {
        self.inner.local_addr()
    }
}

/// An accepted connection: its stream with the send timeout, and its place under the cap
/// (free again when the connection is dropped).
pub struct Connection {
    io: Pin<Box<TimeoutStream<TcpStream>>>,
    _place: OwnedSemaphorePermit,
}

impl AsyncRead for Connection {
    fn poll_read(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &mut ReadBuf<'_>,
    ) -> Poll<io::Result<()>> {
        self.io.as_mut().poll_read(cx, buf)
    }
}

impl AsyncWrite for Connection {
    fn poll_write(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &[u8],
    ) -> Poll<io::Result<usize>> {
        self.io.as_mut().poll_write(cx, buf)
    }

    fn poll_write_vectored(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        bufs: &[io::IoSlice<'_>],
    ) -> Poll<io::Result<usize>> {
        self.io.as_mut().poll_write_vectored(cx, bufs)
    }

    fn is_write_vectored(&self) -> bool {
        self.io.is_write_vectored()
    }

    fn poll_flush(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        self.io.as_mut().poll_flush(cx)
    }

    fn poll_shutdown(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        self.io.as_mut().poll_shutdown(cx)
    }
}
