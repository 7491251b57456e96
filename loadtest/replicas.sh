#!/usr/bin/env bash
# Two replicas sharing a Redis behind haproxy, against one replica alone, in the same run, on
# loopback (see loadtest/README.md, docs/deploy.md). examples/loadgen.rs measures cached and
# uncached GET /predict on each; a short Python pass times Redis round trips and a 64-item job
# posted as batches of 8 by 4 workers. JSON in loadtest/out/replicas/.
# Usage: loadtest/replicas.sh [BASE_PORT]   (uses BASE_PORT .. BASE_PORT+4)
# env: DURATION (s per loadgen run, default 10), CONNECTIONS (default 16).
# Needs redis-server and haproxy (Debian packages redis-server and haproxy; installed here with
# apt-get when missing).
set -euo pipefail
cd "$(dirname "$0")/.."
base_port="${1:-18200}"
duration="${DURATION:-10}"
conns="${CONNECTIONS:-16}"
out=loadtest/out/replicas
mkdir -p "$out"
rm -f "$out"/*.json "$out"/*.log

need=()
command -v redis-server > /dev/null || need+=(redis-server)
command -v haproxy > /dev/null || need+=(haproxy)
if [ ${#need[@]} -gt 0 ]; then
  apt-get install -y "${need[@]}" > /dev/null 2>&1 || { apt-get update > /dev/null && apt-get install -y "${need[@]}" > /dev/null; }
fi
bin=target/release/ptc-brake
loadgen=target/release/examples/loadgen
[ -x "$bin" ] || cargo build --release --locked
[ -x "$loadgen" ] || cargo build --release --locked --example loadgen

single=$base_port r1=$((base_port + 1)) r2=$((base_port + 2)) lb=$((base_port + 3)) redis=$((base_port + 4))
pids=()
cleanup() { for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done; }
trap cleanup EXIT

redis-server --port "$redis" --bind 127.0.0.1 --save '' --appendonly no --dir "$out" > "$out/redis.log" 2>&1 &
pids+=($!)
serve() { # serve PORT LOG [ENV...]
  local port=$1 log=$2
  shift 2
  env PTC_BRAKE__TELEMETRY__FILTER=warn "$@" "$bin" serve --bind "127.0.0.1:$port" > "$log" 2>&1 &
  pids+=($!)
}
serve "$single" "$out/single.log"
for p in "$r1" "$r2"; do
  serve "$p" "$out/replica-$p.log" PTC_BRAKE__CACHE__REDIS_URL="redis://127.0.0.1:$redis/0"
done
# The backend of deploy/haproxy.cfg, with the two loopback replicas as its servers.
cat > "$out/haproxy.cfg" <<CFG
global
    maxconn 4096
defaults
    mode http
    timeout connect 2s
    timeout client 70s
    timeout server 70s
    option http-buffer-request
    retries 2
    retry-on conn-failure empty-response 503
    option redispatch 1
frontend http
    bind 127.0.0.1:$lb
    default_backend ptc-brake
backend ptc-brake
    balance leastconn
    option httpchk GET /readyz
    http-check expect status 200
    default-server inter 2s fall 2 rise 1
    server replica1 127.0.0.1:$r1 check
    server replica2 127.0.0.1:$r2 check
CFG
haproxy -f "$out/haproxy.cfg" -db > "$out/haproxy.log" 2>&1 &
pids+=($!)
for p in "$single" "$r1" "$r2" "$lb"; do
  for _ in $(seq 1 100); do
    curl -fsS --max-time 1 "http://127.0.0.1:$p/readyz" > /dev/null 2>&1 && break
    sleep 0.1
  done
  curl -fsS --max-time 2 "http://127.0.0.1:$p/readyz" > /dev/null || { echo "port $p does not answer" >&2; exit 1; }
done
echo "single replica :$single; replicas :$r1 :$r2 behind haproxy :$lb; redis :$redis ($(curl -fsS "http://127.0.0.1:$r1/readyz"))"

hit_path="/predict?locomotives=1&wagons=3&load=loaded&speed_kmh=90&mu=0.2&motor=ac&notch=3"
# Every request a new question (loadgen replaces {seq}).
miss_path="/predict?locomotives=1&wagons=3&load=loaded&speed_kmh=54.{seq}1&mu=0.2&motor=ac&notch=3"
run() { # run NAME PORT PATH SEQ_START
  echo "== $1: $conns connections, loadgen, $duration s"
  LOADGEN_SEQ_START=$4 timeout $((duration + 60)) "$loadgen" "127.0.0.1:$2" "$3" "$conns" "$duration" > "$out/$1.json"
  python3 - "$out/$1.json" "$1" <<'PY'
import json, os, sys
d = json.load(open(sys.argv[1]))
d["scenario"], d["load_average_after"] = sys.argv[2], os.getloadavg()
json.dump(d, open(sys.argv[1], "w"), indent=1)
l = d["latency_ms"]
print(f'   {d["requests_per_s"]:.0f} req/s, p50 {l["p50"]:.2f} ms, p99 {l["p99"]:.2f} ms, status {d["status"]}, errors {d["errors"]}')
PY
}
for p in "$single" "$lb"; do curl -fsS --max-time 30 "http://127.0.0.1:$p$hit_path" > /dev/null; done
run single_cached "$single" "$hit_path" 0
run replicas_cached "$lb" "$hit_path" 0
run single_uncached "$single" "$miss_path" 0
run replicas_uncached "$lb" "$miss_path" 10000000

python3 - "$out" "$single" "$r1" "$r2" "$lb" "$redis" <<'PY'
import json, os, socket, statistics, sys, threading, time, urllib.error, urllib.request
out, single, r1, r2, lb, redis = sys.argv[1], *map(int, sys.argv[2:])

def metrics(port):
    m = {}
    for line in urllib.request.urlopen(f"http://127.0.0.1:{port}/metrics", timeout=10).read().decode().splitlines():
        if line and not line.startswith("#"):
            k, _, v = line.rpartition(" ")
            m[k] = float(v)
    return m

def total(m, name):
    return sum(v for k, v in m.items() if k == name or k.startswith(name + "{"))

# Redis round trips from this host: PING, and GET of one real shared prediction.
s = socket.create_connection(("127.0.0.1", redis))
s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
reader = s.makefile("rb")
def resp(*args):
    """One command, its reply: a bulk string's bytes, an array of bulk strings, or the line."""
    s.sendall(b"".join([f"*{len(args)}\r\n".encode()] + [f"${len(a)}\r\n".encode() + a + b"\r\n" for a in args]))
    def one():
        line = reader.readline()
        if line.startswith(b"$"):
            n = int(line[1:])
            return reader.read(n + 2)[:-2] if n >= 0 else None
        if line.startswith(b"*"):
            return [one() for _ in range(int(line[1:]))]
        return line.rstrip()
    return one()
def timed(n, *args):
    t = []
    for _ in range(n):
        t0 = time.perf_counter(); v = resp(*args); t.append(time.perf_counter() - t0)
    t.sort()
    return v, {"median_ms": 1e3 * statistics.median(t), "p99_ms": 1e3 * t[int(0.99 * len(t)) - 1], "samples": n}
_, ping = timed(2000, b"PING")
# Any one shared prediction (this private instance holds only this run's entries).
cursor, names = b"0", []
while not names:
    cursor, names = resp(b"SCAN", cursor, b"MATCH", b"ptc-brake:prediction:*", b"COUNT", b"100")
value, get = timed(2000, b"GET", names[0])
get["value_bytes"], get["key_bytes"] = len(value), len(names[0])

# A 64-item job of distinct requests, as a client would spread it: 4 workers, each posting
# batches of 8; an item refused with 503 (pool full) goes back in the queue after Retry-After.
def job(port, offset):
    import queue
    todo = queue.Queue()
    for i in range(64):
        todo.put({"consist": [{"preset": "locomotive_sd90mac"}, {"preset": "wagon_loaded", "count": 3}],
                  "initial_speed_kmh": 60 + offset + i * 0.01 + 0.001, "adhesion": {"constant": 0.2},
                  "braking": {"motor": "ac", "control": {"notch": 3}}})
    done, refused, lock = [0], [0], threading.Lock()
    def worker():
        while True:
            with lock:
                if done[0] >= 64:
                    return
            chunk = []
            while len(chunk) < 8:
                try:
                    chunk.append(todo.get_nowait())
                except queue.Empty:
                    break
            if not chunk:
                time.sleep(0.01)
                continue
            req = urllib.request.Request(f"http://127.0.0.1:{port}/predict/batch", json.dumps(chunk).encode(),
                                         {"Content-Type": "application/json"})
            try:
                items = json.load(urllib.request.urlopen(req, timeout=120))
            except urllib.error.HTTPError as e:
                if e.code != 503:
                    raise
                items = [{"status": 503} for _ in chunk]
            again = [c for c, it in zip(chunk, items) if it["status"] == 503]
            for c in again:
                todo.put(c)
            with lock:
                done[0] += len(chunk) - len(again)
                refused[0] += len(again)
            if again:
                time.sleep(1.0)
    t0 = time.perf_counter()
    ts = [threading.Thread(target=worker) for _ in range(4)]
    [t.start() for t in ts]; [t.join() for t in ts]
    return {"items": 64, "workers": 4, "batch_items": 8, "refused_and_resent": refused[0],
            "wall_ms": 1e3 * (time.perf_counter() - t0)}

before = {p: metrics(p) for p in (r1, r2)}
jobs = {"single": job(single, 0), "replicas": job(lb, 50)}
after = {p: metrics(p) for p in (r1, r2)}
sim = lambda m: (total(m, 'ptc_brake_simulation_duration_seconds_sum'), total(m, 'ptc_brake_simulation_duration_seconds_count'))
per_replica = {}
for p in (r1, r2):
    m = after[p]
    per_replica[str(p)] = {k: total(m, "ptc_brake_" + k) for k in
        ("simulations_total", "cache_local_hits_total", "cache_shared_hits_total", "cache_shared_misses_total",
         "cache_shared_errors_total", "redis_up")}
    (s1, n1), (s2, n2) = sim(before[p]), sim(m)
    per_replica[str(p)]["job_simulations"] = n2 - n1
    per_replica[str(p)]["job_mean_simulation_ms"] = 1e3 * (s2 - s1) / (n2 - n1) if n2 > n1 else None
ms = metrics(single)
ssum, scount = sim(ms)
summary = {
    "date_utc": time.strftime("%Y-%m-%d %H:%M", time.gmtime()), "cores": os.cpu_count(), "load_average": os.getloadavg(),
    "scenarios": {n: json.load(open(f"{out}/{n}.json")) for n in ("single_cached", "replicas_cached", "single_uncached", "replicas_uncached")},
    "single_mean_simulation_ms": 1e3 * ssum / scount, "redis_ping": ping, "redis_get_prediction": get,
    "job_64_items": jobs, "replicas": per_replica,
}
json.dump(summary, open(f"{out}/summary.json", "w"), indent=1)
print(f'single replica: mean simulation {summary["single_mean_simulation_ms"]:.2f} ms over {scount:.0f}')
print(f'redis from this host: PING median {ping["median_ms"]:.3f} ms p99 {ping["p99_ms"]:.3f} ms; '
      f'GET of a {get["value_bytes"]}-byte prediction (key {get["key_bytes"]} bytes) median {get["median_ms"]:.3f} ms p99 {get["p99_ms"]:.3f} ms')
for k, v in jobs.items():
    print(f'64 distinct items, 4 workers posting batches of 8, {k}: {v["wall_ms"]:.0f} ms, {v["refused_and_resent"]} refused and resent')
for p, v in per_replica.items():
    print(f'replica :{p}: {json.dumps(v)}')
PY
