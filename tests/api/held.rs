//! Answers a client does not read: counted until taken, new work refused with 503 while more
//! than `server.max_held_response_bytes` are held, freed when the connection closes. Over real
//! sockets, with the reading client's receive buffer kept small so that its unread answer stays
//! in the service rather than in the kernel's buffers.

use crate::helpers::spawn_app_with;
use serde_json::json;
use std::time::{Duration, Instant};
use tokio::io::AsyncWriteExt;
use tokio::net::{TcpSocket, TcpStream};

/// A traced stop of 3 + 100 library vehicles every 0.05 s: an answer of 7.7 MB (measured), of which
/// the kernel's socket buffers and hyper's take about 3.2 MB (measured on loopback) before the
/// service must hold the rest.
fn traced_request(speed_kmh: f64) -> String {
    json!({
        "consist": [{"preset": "locomotive_es44ac", "count": 3}, {"preset": "covered_hopper_loaded", "count": 100}],
        "initial_speed_kmh": speed_kmh,
        "adhesion": {"constant": 0.25},
        "braking": {"pneumatic": {"application": "full_service"}},
        // The trace's bound is taken at max_time_s (1,800 s by default): 150 s lets a 0.05 s
        // interval through for the 97 s stop.
        "model": {"max_time_s": 150},
        "output": {"trace": true, "trace_interval_s": 0.05},
    })
    .to_string()
}

/// Sends a request on a connection with a 4 KiB receive buffer and never reads the answer.
async fn unread(addr: std::net::SocketAddr, body: &str) -> TcpStream {
    let socket = TcpSocket::new_v4().expect("socket");
    socket.set_recv_buffer_size(4096).expect("a small receive buffer");
    let mut stream = socket.connect(addr).await.expect("connect");
    let head = format!(
        "POST /predict HTTP/1.1\r\nhost: test\r\ncontent-type: application/json\r\ncontent-length: {}\r\n\r\n",
        body.len()
    );
    stream.write_all(head.as_bytes()).await.expect("write");
    stream.write_all(body.as_bytes()).await.expect("write");
    stream
}

async fn until(what: &str, limit: Duration, mut done: impl FnMut() -> bool) {
    let t0 = Instant::now();
    while !done() {
        assert!(t0.elapsed() < limit, "{what}: not within {limit:?}");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_unread_answer_is_held_and_counted_and_new_work_waits_until_it_is_freed() {
    const LIMIT: usize = 1_000_000;
    let app = spawn_app_with(|s| s.server.max_held_response_bytes = LIMIT).await;
    let held = app.state.held.clone();
    let stream = unread(app.addr, &traced_request(80.0)).await;
    // The answer is built (a fraction of a second of simulation) and mostly left unsent.
    until("the unread answer is held", Duration::from_secs(60), || held.bytes() > LIMIT).await;
    let refused = app.post("/predict", &serde_json::from_str(&traced_request(70.0)).unwrap()).await;
    let p = refused.problem(503);
    assert_eq!(p["type"], "/problems/responses-held", "{p}");
    assert!(refused.headers.contains_key("retry-after"), "{:?}", refused.headers);
    assert!(p["detail"].as_str().unwrap_or_default().contains("server.max_held_response_bytes"), "{p}");
    let (status, metrics) = app.get_text("/metrics").await;
    assert_eq!(status, 200);
    assert!(metrics.contains("ptc_brake_response_bytes_held"), "the gauge is exported");
    // Closing the connection frees its answer at once, and work is taken again.
    drop(stream);
    until("the closed connection's answer is freed", Duration::from_secs(10), || held.bytes() == 0).await;
    let served = app.post("/predict", &serde_json::from_str(&traced_request(70.0)).unwrap()).await;
    assert_eq!(served.status, 200, "{}", served.body);
    assert_eq!(held.bytes(), 0, "a read answer is no longer held");
}
