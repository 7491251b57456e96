#!/usr/bin/env bash
# Fairness of the pool: the latency of a cheap uncached GET /predict (a new speed each request,
# so every one is a simulation), first on the idle server, then while 1,000-sample requests
# run one after the other, in the same run. Also counts /readyz answers that were not 200
# during the load. See loadtest/README.md.
# Usage: loadtest/fairness.sh [PORT]
# env: DURATION (s per phase, default 20), CONNECTIONS (cheap requests in flight, default 1),
#      RATE (cheap requests per second, sent on a fixed schedule; default none: each connection
#      sends its next request as soon as it has the answer, so the cheap requests alone keep
#      one worker busy all the time),
#      HEAVY_SAMPLES (default 1000), PTC_BRAKE_BIN (another binary, e.g. a build of an older
#      commit, for a before/after comparison), OUT (default loadtest/out/fairness).
set -euo pipefail
cd "$(dirname "$0")/.."
port="${1:-18300}"
duration="${DURATION:-20}"
connections="${CONNECTIONS:-1}"
rate="${RATE:-}"
heavy_samples="${HEAVY_SAMPLES:-1000}"
out="${OUT:-loadtest/out/fairness}"
mkdir -p "$out"
rm -f "$out"/*.json "$out"/*.tsv "$out"/stop
. loadtest/lib.sh
loadgen=target/release/examples/loadgen
[ -x "$loadgen" ] || cargo build --release --locked --example loadgen
start_server "$port" "$out/server.log"
metric() { curl -fsS --max-time 5 "$base/metrics" | awk -v m="$1" '$1 == m {print $2}'; }

# The cheap request: 1 SD90MAC + 3 loaded wagons, notch 2, μ 0.3, at 54.x km/h, x unique.
cheap='/predict?locomotives=1&wagons=3&speed_kmh=54.{seq}1&mu=0.3&notch=2'
# The heavy one: the same train at 60 km/h with 1,000 plain samples (every sample simulated;
# about 4 s on 2 idle cores), a new seed each time so that none is a cache hit.
heavy_body() {
  printf '{"consist":[{"preset":"locomotive_sd90mac"},{"preset":"wagon_loaded","count":3}],"initial_speed_kmh":60,"adhesion":{"constant":0.3},"braking":{"control":{"notch":2}},"uncertainty":{"scheme":"plain","samples":%s,"adhesion_relative_sd":0.1,"mass_relative_sd":0.03,"seed":%s}}' "$heavy_samples" "$1"
}

phase() { # phase NAME SEQ_START: loadgen against the cheap request for DURATION s
  echo "== $1: $connections connection(s), ${rate:-closed loop}${rate:+ requests/s}, $duration s"
  LOADGEN_SEQ_START="$2" timeout $((duration + 60)) "$loadgen" "127.0.0.1:$port" "$cheap" "$connections" "$duration" \
    $rate > "$out/$1.json"
  python3 - "$out/$1.json" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
l = d["latency_ms"]
print(f"   {d['requests']} requests, p50 {l['p50']:.2f} ms, p99 {l['p99']:.2f} ms, max {l['max']:.2f} ms, status {d['status']}")
PY
}

uptime > "$out/uptime-before.txt"
# Warm up (first-touch allocations, the page cache), then the idle baseline.
LOADGEN_SEQ_START=900000 "$loadgen" "127.0.0.1:$port" "$cheap" 1 2 > /dev/null
phase idle 0

# The heavy requests, back to back, each one's status and time recorded.
(
  seed=1
  while [ ! -e "$out/stop" ]; do
    heavy_body "$seed" | curl -s -o /dev/null -w "%{http_code}\t%{time_total}\n" -X POST "$base/predict" \
      -H 'content-type: application/json' --data-binary @- >> "$out/heavy.tsv" || true
    seed=$((seed + 1))
  done
) &
heavy_pid=$!
# /readyz every 100 ms while the heavy requests run.
(
  while [ ! -e "$out/stop" ]; do
    curl -s -o /dev/null -w "%{http_code}\n" --max-time 2 "$base/readyz" >> "$out/readyz.tsv" || echo 000 >> "$out/readyz.tsv"
    sleep 0.1
  done
) &
ready_pid=$!
# Wait until the first heavy request runs.
for _ in $(seq 1 100); do
  [ "$(metric ptc_brake_pool_busy_slots)" -ge 1 ] 2>/dev/null && break
  sleep 0.05
done
sleep 0.5
phase loaded 1000000
touch "$out/stop"
wait "$heavy_pid" "$ready_pid" 2>/dev/null || true
uptime > "$out/uptime-after.txt"
curl -fsS --max-time 5 "$base/metrics" > "$out/metrics.txt"

python3 - "$out" "$(nproc)" "${PTC_BRAKE_BIN:-target/release/ptc-brake}" "$heavy_samples" <<'PY'
import json, sys
out, cores, binary, heavy_samples = sys.argv[1], int(sys.argv[2]), sys.argv[3], int(sys.argv[4])
idle, loaded = (json.load(open(f"{out}/{n}.json")) for n in ("idle", "loaded"))
heavy = [l.split("\t") for l in open(f"{out}/heavy.tsv").read().split("\n") if l]
ready = [l for l in open(f"{out}/readyz.tsv").read().split("\n") if l]
waits = {}
for line in open(f"{out}/metrics.txt"):
    if line.startswith("ptc_brake_pool_queue_wait_seconds_") and ("_sum" in line or "_count" in line):
        name, value = line.rsplit(" ", 1)
        waits[name] = float(value)
heavy_ok = [float(t) for s, t in heavy if s == "200"]
d = {
    "binary": binary,
    "rate_per_s": float(rate) if (rate := __import__("os").environ.get("RATE")) else None,
    "cores": cores,
    "cheap_request": "GET /predict, 1 SD90MAC + 3 loaded wagons, notch 2, mu 0.3, a new speed each request",
    "heavy_request": f"POST /predict, the same train at 60 km/h, notch 2, {heavy_samples} plain samples, a new seed each",
    "idle": idle,
    "loaded": loaded,
    "p99_ratio": loaded["latency_ms"]["p99"] / idle["latency_ms"]["p99"],
    "p50_ratio": loaded["latency_ms"]["p50"] / idle["latency_ms"]["p50"],
    "loaded_non_200_share": 1 - loaded["status"].get("200", 0) / max(loaded["requests"], 1),
    "heavy_requests": {s: sum(1 for x in heavy if x[0] == s) for s in sorted({x[0] for x in heavy})},
    "heavy_seconds_ok": heavy_ok,
    "readyz_answers": {s: ready.count(s) for s in sorted(set(ready))},
    "queue_wait_metrics": waits,
    "uptime_before": open(f"{out}/uptime-before.txt").read().strip(),
    "uptime_after": open(f"{out}/uptime-after.txt").read().strip(),
}
json.dump(d, open(f"{out}/summary.json", "w"), indent=1)
print(f'p99 idle {idle["latency_ms"]["p99"]:.2f} ms, loaded {loaded["latency_ms"]["p99"]:.2f} ms: ratio {d["p99_ratio"]:.2f}; '
      f'non-200 under load {d["loaded_non_200_share"]:.1%}; heavy {d["heavy_requests"]} ({", ".join(f"{t:.1f}" for t in heavy_ok)} s); '
      f'/readyz {d["readyz_answers"]}')
PY
