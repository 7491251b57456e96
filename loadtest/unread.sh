#!/usr/bin/env bash
# Unread answers against the release server on loopback: CLIENTS connections (default 8) each
# ask for a large traced answer (3 + 100 library vehicles, a 0.02 s trace, about 19 MB) and never
# read it. Checks that the bytes held for them stay near server.max_held_response_bytes (set to
# 64 MiB here) instead of growing with every client, that a further request is refused with 503
# `/problems/responses-held` while they are held, that closing them frees everything and the
# next request is served; prints resident memory before, while held and after.
# Usage: loadtest/unread.sh [PORT]   (builds target/release/ptc-brake if missing)
set -euo pipefail
cd "$(dirname "$0")/.."
port="${1:-18097}"
clients="${CLIENTS:-8}"
export PTC_BRAKE__SERVER__MAX_HELD_RESPONSE_BYTES=67108864
. loadtest/lib.sh
start_server "$port" /tmp/ptc-brake-unread.log
rss() { awk '/VmRSS/ {print $2 " kB"}' "/proc/$pid/status"; }
echo "RSS before: $(rss)"
python3 - "$port" "$clients" "$pid" <<'PY'
import json, socket, sys, time, urllib.error, urllib.request
port, n, pid = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
base = f"http://127.0.0.1:{port}"
def request(speed):
    return json.dumps({
        "consist": [{"preset": "locomotive_es44ac", "count": 3}, {"preset": "covered_hopper_loaded", "count": 100}],
        "initial_speed_kmh": speed, "adhesion": {"constant": 0.25},
        "braking": {"pneumatic": {"application": "full_service"}},
        "model": {"max_time_s": 150}, "output": {"trace": True, "trace_interval_s": 0.02},
    }).encode()
def held():
    text = urllib.request.urlopen(base + "/metrics").read().decode()
    return next((float(l.split()[1]) for l in text.splitlines() if l.startswith("ptc_brake_response_bytes_held ")), 0.0)
def rss():
    return next(l.split()[1] for l in open(f"/proc/{pid}/status") if l.startswith("VmRSS")) + " kB"
socks = []
for i in range(n):
    body = request(80 - i)
    s = socket.socket()
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    s.connect(("127.0.0.1", port))
    s.sendall(b"POST /predict HTTP/1.1\r\nhost: x\r\ncontent-type: application/json\r\n"
              b"content-length: %d\r\n\r\n" % len(body) + body)
    socks.append(s)
    time.sleep(1.5)  # one answer built before the next asks, so the bound can refuse it
time.sleep(3)
most = held()
print(f"unread: {n} clients, {most / 2**20:.1f} MiB held (bound 64 MiB), RSS {rss()}")
try:
    urllib.request.urlopen(urllib.request.Request(base + "/predict", data=request(60), headers={"content-type": "application/json"}))
    refused = False
except urllib.error.HTTPError as e:
    refused = e.code == 503 and "responses-held" in e.read().decode()
print(f"unread: a further request refused with responses-held: {refused}")
for s in socks:
    s.close()
t0 = time.time()
while held() > 0 and time.time() - t0 < 10:
    time.sleep(0.1)
freed = held() == 0
served = urllib.request.urlopen(urllib.request.Request(base + "/predict", data=request(60), headers={"content-type": "application/json"})).status == 200
print(f"unread: freed after close: {freed}, next request served: {served}, RSS {rss()}")
# One answer past the bound is the most it can be over: the check is before a request's work.
ok = refused and freed and served and most < 64 * 2**20 + 25 * 2**20
sys.exit(0 if ok else 1)
PY
echo "RSS after: $(rss)"
