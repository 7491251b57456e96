//! A Redis connection whose replies are bounded in size as they arrive. redis-rs buffers a reply
//! whole before handing it over and has no limit of its own, so a Redis that ignores GETRANGE's
//! range (or anything that speaks RESP on that port) could make the service buffer a 1 GiB
//! reply. Here the socket is read through [`ReplyBound`], which follows the RESP framing byte by
//! byte and fails the connection as soon as a length header or a line announces more than the
//! bound, before the payload is read: a reply costs at most the bound plus one read.
//!
//! [`BoundedConnection`] is what the shared cache talks to: one multiplexed connection over
//! that socket, made on first use and again after a failure (the shared cache's own health
//! decides when to try).

use redis::aio::{ConnectionLike, MultiplexedConnection};
use redis::{AsyncConnectionConfig, Cmd, ConnectionAddr, Pipeline, RedisConnectionInfo, RedisFuture, Value};
use std::io;
use std::pin::Pin;
use std::sync::{Arc, Mutex};
use std::task::{Context, Poll};
use std::time::Duration;
use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::net::TcpStream;

/// Longest length header accepted (bytes): a sign, 20 digits and the CR, with room to spare.
const LENGTH_LINE_BYTES: u64 = 32;

/// Where in the RESP framing the next byte falls.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Frame {
    /// A reply's (or an element's) type byte.
    Type,
    /// The rest of a line up to LF: a simple value, or the length of a bulk value
    /// (`bulk`) whose digits are summed into `length`.
    Line { bulk: bool, length: u64, negative: bool, bytes: usize },
    /// Payload bytes of a bulk value still to come, its CRLF included.
    Payload(u64),
}

/// The RESP framing of a byte stream, refusing any value longer than `max_bytes`.
#[derive(Clone, Debug)]
pub struct RespScanner {
    frame: Frame,
    max_bytes: u64,
}

impl RespScanner {
    /// A scanner at the start of a reply.
    pub fn new(max_bytes: usize) -> Self {
        Self { frame: Frame::Type, max_bytes: max_bytes as u64 }
    }

    /// Follows `bytes`; an error as soon as a value announces (or a line runs) past the bound.
    pub fn scan(&mut self, mut bytes: &[u8]) -> Result<(), String> {
        while let Some((&b, rest)) = bytes.split_first() {
            match &mut self.frame {
                Frame::Payload(n) => {
                    // Skip the payload in one step.
                    let take = (*n).min(bytes.len() as u64);
                    *n -= take;
                    bytes = &bytes[take as usize..];
                    if *n == 0 {
                        self.frame = Frame::Type;
                    }
                    continue;
                }
                Frame::Type => {
                    // Blob string, verbatim string, blob error (RESP2 and RESP3).
                    let bulk = matches!(b, b'$' | b'=' | b'!');
                    self.frame = Frame::Line { bulk, length: 0, negative: false, bytes: 0 };
                }
                Frame::Line { bulk, length, negative, bytes: seen } => {
                    if b == b'\n' {
                        self.frame = match (*bulk, *negative) {
                            (true, false) => Frame::Payload(*length + 2),
                            // `$-1`: a null, no payload; any other line ends here.
                            _ => Frame::Type,
                        };
                        if let Frame::Payload(n) = self.frame {
                            if n - 2 > self.max_bytes {
                                return Err(format!(
                                    "a reply of {} bytes, above the bound of {}",
                                    n - 2,
                                    self.max_bytes
                                ));
                            }
                        }
                    } else {
                        *seen += 1;
                        // A length header is a few digits; any other line is a value itself.
                        let most = if *bulk { LENGTH_LINE_BYTES } else { self.max_bytes };
                        if *seen as u64 > most {
                            return Err(format!("a reply line longer than the bound of {most} bytes"));
                        }
                        if *bulk {
                            match b {
                                b'-' => *negative = true,
                                b'0'..=b'9' => *length = length.saturating_mul(10).saturating_add(u64::from(b - b'0')),
                                _ => {}
                            }
                        }
                    }
                }
            }
            bytes = rest;
        }
        Ok(())
    }
}

/// A socket read through a [`RespScanner`]: a reply past the bound is an I/O error on the
/// connection instead of a buffer that grows with it.
pub struct ReplyBound<S> {
    inner: S,
    scanner: RespScanner,
}

impl<S> ReplyBound<S> {
    /// `inner`, its replies bounded to `max_bytes` a value.
    pub fn new(inner: S, max_bytes: usize) -> Self {
        Self { inner, scanner: RespScanner::new(max_bytes) }
    }
}

impl<S: AsyncRead + Unpin> AsyncRead for ReplyBound<S> {
    fn poll_read(mut self: Pin<&mut Self>, cx: &mut Context<'_>, buf: &mut ReadBuf<'_>) -> Poll<io::Result<()>> {
        let before = buf.filled().len();
        let this = &mut *self;
        match Pin::new(&mut this.inner).poll_read(cx, buf) {
            Poll::Ready(Ok(())) => {
                let fresh = &buf.filled()[before..];
                match this.scanner.scan(fresh) {
                    Ok(()) => Poll::Ready(Ok(())),
                    Err(why) => Poll::Ready(Err(io::Error::new(io::ErrorKind::InvalidData, why))),
                }
            }
            other => other,
        }
    }
}

impl<S: AsyncWrite + Unpin> AsyncWrite for ReplyBound<S> {
    fn poll_write(mut self: Pin<&mut Self>, cx: &mut Context<'_>, buf: &[u8]) -> Poll<io::Result<usize>> {
        Pin::new(&mut self.inner).poll_write(cx, buf)
    }

    fn poll_flush(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.inner).poll_flush(cx)
    }

    fn poll_shutdown(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.inner).poll_shutdown(cx)
    }
}

/// One multiplexed Redis connection over a [`ReplyBound`] socket, made on first use and made
/// again on the call after one that failed on the connection.
#[derive(Clone)]
pub struct BoundedConnection {
    inner: Arc<Inner>,
}

struct Inner {
    host: String,
    port: u16,
    redis: RedisConnectionInfo,
    timeout: Duration,
    max_reply_bytes: usize,
    current: Mutex<Option<MultiplexedConnection>>,
    connecting: tokio::sync::Mutex<()>,
}

impl BoundedConnection {
    /// A connection to `client`'s TCP address (a `redis://` URL), each call and connection
    /// attempt bounded by `timeout`, each reply value by `max_reply_bytes`. Connects lazily.
    pub fn new(client: &redis::Client, timeout: Duration, max_reply_bytes: usize) -> Result<Self, String> {
        let info = client.get_connection_info();
        let ConnectionAddr::Tcp(host, port) = info.addr() else {
            return Err(format!("only redis:// (TCP) is supported, not {}", info.addr()));
        };
        Ok(Self {
            inner: Arc::new(Inner {
                host: host.clone(),
                port: *port,
                redis: info.redis_settings().clone(),
                timeout,
                max_reply_bytes,
                current: Mutex::new(None),
                connecting: tokio::sync::Mutex::new(()),
            }),
        })
    }

    fn current(&self) -> Option<MultiplexedConnection> {
        self.inner.current.lock().unwrap_or_else(|p| p.into_inner()).clone()
    }

    fn set(&self, conn: Option<MultiplexedConnection>) {
        *self.inner.current.lock().unwrap_or_else(|p| p.into_inner()) = conn;
    }

    async fn connection(&self) -> redis::RedisResult<MultiplexedConnection> {
        if let Some(c) = self.current() {
            return Ok(c);
        }
        // One caller connects; the others wait for its connection.
        let _one = self.inner.connecting.lock().await;
        if let Some(c) = self.current() {
            return Ok(c);
        }
        let i = &self.inner;
        let stream = tokio::time::timeout(i.timeout, TcpStream::connect((i.host.as_str(), i.port)))
            .await
            .map_err(|_| io::Error::new(io::ErrorKind::TimedOut, "connecting to Redis timed out"))??;
        stream.set_nodelay(true)?;
        let config = AsyncConnectionConfig::new().set_response_timeout(Some(i.timeout));
        let (conn, driver) =
            MultiplexedConnection::new_with_config(&i.redis, ReplyBound::new(stream, i.max_reply_bytes), config)
                .await?;
        tokio::spawn(driver);
        self.set(Some(conn.clone()));
        Ok(conn)
    }

    /// After a failure on the connection (not a Redis error reply), the next call connects anew.
    fn after<T>(&self, r: redis::RedisResult<T>) -> redis::RedisResult<T> {
        if let Err(e) = &r {
            if e.is_io_error() || e.is_timeout() || e.is_connection_dropped() || e.is_unrecoverable_error() {
                self.set(None);
            }
        }
        r
    }
}

impl ConnectionLike for BoundedConnection {
    fn req_packed_command<'a>(&'a mut self, cmd: &'a Cmd) -> RedisFuture<'a, Value> {
        Box::pin(async move {
            let r = match self.connection().await {
                Ok(mut c) => c.req_packed_command(cmd).await,
                Err(e) => Err(e),
            };
            self.after(r)
        })
    }

    fn req_packed_commands<'a>(
        &'a mut self,
        pipeline: &'a Pipeline,
        offset: usize,
        count: usize,
    ) -> RedisFuture<'a, Vec<Value>> {
        Box::pin(async move {
            let r = match self.connection().await {
                Ok(mut c) => c.req_packed_commands(pipeline, offset, count).await,
                Err(e) => Err(e),
            };
            self.after(r)
        })
    }

    fn get_db(&self) -> i64 {
        self.inner.redis.db()
    }
}

#[cfg(test)]
mod tests {
    use super::RespScanner;

    #[test]
    fn the_framing_is_followed_and_a_long_value_refused_at_its_header() {
        let mut s = RespScanner::new(10);
        // A pipeline's replies: an array of a bulk string and an integer, a null, a status.
        assert!(s.scan(b"*2\r\n$5\r\nhello\r\n:42\r\n$-1\r\n+OK\r\n").is_ok());
        // Split anywhere, the same.
        let mut s = RespScanner::new(10);
        for b in b"$10\r\n0123456789\r\n=7\r\ntxt:abc\r\n" {
            assert!(s.scan(&[*b]).is_ok());
        }
        // A value announced past the bound is refused before its payload.
        let mut s = RespScanner::new(10);
        let e = s.scan(b"$1073741824\r\n").unwrap_err();
        assert!(e.contains("1073741824"), "{e}");
        // So is a line that never ends.
        let mut s = RespScanner::new(10);
        assert!(s.scan(b"+0123456789012345").is_err());
    }
}
