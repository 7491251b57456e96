//! A small closed-loop HTTP/1.1 load generator for `loadtest/run.sh`'s latency scenario: N
//! keep-alive connections on one thread, each sending `GET PATH` and waiting for the whole
//! answer before the next, every latency timed with the monotonic clock and kept, so the
//! percentiles are exact and can be checked against the throughput (Little's law: mean
//! latency × requests/s ≤ connections).
//!
//! ```sh
//! cargo run --release --example loadgen -- 127.0.0.1:8080 '/predict?…' 16 10 [RATE]
//! ```
//!
//! Arguments: address, path, connections, seconds, and optionally a total request rate: each
//! connection then sends on a fixed schedule (connections / RATE apart) and a latency counts
//! from the scheduled send, so a stall is not hidden by the requests it delayed. Prints one
//! JSON object.
//!
//! A `{seq}` in PATH is replaced by a number unique to each request (counting from the
//! environment's `LOADGEN_SEQ_START`, default 0), so every request can ask a new question:
//! `'/predict?speed_kmh=54.{seq}1&mu=0.3'` is a cache miss each time (the trailing digit keeps
//! two numbers from spelling one speed).
#![forbid(unsafe_code)]

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;

type Error = Box<dyn std::error::Error + Send + Sync>;

struct Outcome {
    latencies_us: Vec<u64>,
    statuses: BTreeMap<u16, u64>,
    errors: u64,
}

/// Reads one response (status line, headers, `content-length` body) into `buf`, which may
/// already hold its start; returns the status and leaves any following bytes in `buf`.
async fn read_response(stream: &mut TcpStream, buf: &mut Vec<u8>) -> Result<u16, Error> {
    let mut chunk = [0u8; 16384];
    loop {
        if let Some(end) = buf.windows(4).position(|w| w == b"\r\n\r\n") {
            let head = std::str::from_utf8(&buf[..end])?;
            let status: u16 = head.split(' ').nth(1).ok_or("no status")?.parse()?;
            let length: usize = head
                .lines()
                .find_map(|l| {
                    let (k, v) = l.split_once(':')?;
                    k.eq_ignore_ascii_case("content-length").then(|| v.trim().parse().ok())?
                })
                .ok_or("no content-length")?;
            let total = end + 4 + length;
            while buf.len() < total {
                let n = stream.read(&mut chunk).await?;
                if n == 0 {
                    return Err("connection closed".into());
                }
                buf.extend_from_slice(&chunk[..n]);
            }
            buf.drain(..total);
            return Ok(status);
        }
        let n = stream.read(&mut chunk).await?;
        if n == 0 {
            return Err("connection closed".into());
        }
        buf.extend_from_slice(&chunk[..n]);
    }
}

/// The request for one GET, `{seq}` in the path replaced by the next number.
struct Requests {
    addr: String,
    path: String,
    seq: Option<Arc<AtomicU64>>,
}

impl Requests {
    fn next(&self) -> Vec<u8> {
        let path = match &self.seq {
            Some(seq) => self.path.replace("{seq}", &seq.fetch_add(1, Ordering::Relaxed).to_string()),
            None => self.path.clone(),
        };
        format!("GET {path} HTTP/1.1\r\nHost: {}\r\n\r\n", self.addr).into_bytes()
    }
}

async fn connection(addr: String, requests: Arc<Requests>, until: Instant, interval: Option<Duration>) -> Outcome {
    let mut out = Outcome { latencies_us: Vec::new(), statuses: BTreeMap::new(), errors: 0 };
    let Ok(mut stream) = TcpStream::connect(&addr).await else {
        out.errors += 1;
        return out;
    };
    let _ = stream.set_nodelay(true);
    let mut buf = Vec::with_capacity(32768);
    let mut next = Instant::now();
    while Instant::now() < until {
        let start = match interval {
            Some(dt) => {
                tokio::time::sleep_until(next.into()).await;
                let scheduled = next;
                next += dt;
                scheduled
            }
            None => Instant::now(),
        };
        if stream.write_all(&requests.next()).await.is_err() {
            out.errors += 1;
            break;
        }
        match read_response(&mut stream, &mut buf).await {
            Ok(status) => {
                out.latencies_us.push(u64::try_from(start.elapsed().as_micros()).unwrap_or(u64::MAX));
                *out.statuses.entry(status).or_default() += 1;
            }
            Err(_) => {
                out.errors += 1;
                break;
            }
        }
    }
    out
}

fn main() -> Result<(), Error> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [addr, path, conns, secs, rest @ ..] = args.as_slice() else {
        return Err("usage: loadgen ADDR PATH CONNECTIONS SECONDS [RATE]".into());
    };
    let conns: usize = conns.parse()?;
    let secs: f64 = secs.parse()?;
    let rate: Option<f64> = rest.first().map(|r| r.parse()).transpose()?;
    let interval = rate.map(|r| Duration::from_secs_f64(conns as f64 / r));
    let seq_start: u64 = std::env::var("LOADGEN_SEQ_START").ok().map(|s| s.parse()).transpose()?.unwrap_or(0);
    let seq = path.contains("{seq}").then(|| Arc::new(AtomicU64::new(seq_start)));
    let requests = Arc::new(Requests { addr: addr.clone(), path: path.clone(), seq });
    let runtime = tokio::runtime::Builder::new_current_thread().enable_all().build()?;
    let (outcomes, elapsed) = runtime.block_on(async {
        let t0 = Instant::now();
        let until = t0 + Duration::from_secs_f64(secs);
        let tasks: Vec<_> =
            (0..conns).map(|_| tokio::spawn(connection(addr.clone(), requests.clone(), until, interval))).collect();
        let mut outcomes = Vec::new();
        for t in tasks {
            outcomes.push(t.await?);
        }
        Ok::<_, Error>((outcomes, t0.elapsed().as_secs_f64()))
    })?;
    let mut lat: Vec<u64> = outcomes.iter().flat_map(|o| o.latencies_us.iter().copied()).collect();
    lat.sort_unstable();
    let mut statuses: BTreeMap<u16, u64> = BTreeMap::new();
    for o in &outcomes {
        for (s, n) in &o.statuses {
            *statuses.entry(*s).or_default() += n;
        }
    }
    let errors: u64 = outcomes.iter().map(|o| o.errors).sum();
    let n = lat.len();
    let q = |p: f64| -> f64 {
        if n == 0 {
            return 0.0;
        }
        let i = ((p * n as f64).ceil() as usize).clamp(1, n) - 1;
        lat[i] as f64 / 1e3
    };
    let mean_ms = if n == 0 { 0.0 } else { lat.iter().sum::<u64>() as f64 / n as f64 / 1e3 };
    let rps = n as f64 / elapsed;
    let statuses: BTreeMap<String, u64> = statuses.into_iter().map(|(k, v)| (k.to_string(), v)).collect();
    let summary = serde_json::json!({
        "generator": "examples/loadgen.rs",
        "connections": conns,
        "target_rate_per_s": rate,
        "duration_s": elapsed,
        "requests": n,
        "requests_per_s": rps,
        "latency_ms": {"mean": mean_ms, "p50": q(0.50), "p90": q(0.90), "p99": q(0.99), "p999": q(0.999),
                       "max": lat.last().map_or(0.0, |&m| m as f64 / 1e3)},
        // Closed loop: at most 1 (each connection has one request in flight at a time).
        "littles_law_ratio": mean_ms / 1e3 * rps / conns as f64,
        "errors": errors,
        "status": statuses,
    });
    println!("{summary}");
    Ok(())
}
