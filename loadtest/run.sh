#!/usr/bin/env bash
# Load test of the release server over loopback with wrk: seven bounded scenarios, one JSON
# summary each in loadtest/out/ (plus summary.json with all of them). See loadtest/README.md.
# Usage: loadtest/run.sh [PORT]   env: DURATION (s per scenario, default 10), SOAK (s, default 60)
set -euo pipefail
cd "$(dirname "$0")/.."
port="${1:-18100}"
duration="${DURATION:-10}"
soak="${SOAK:-60}"
out=loadtest/out
export LOADTEST_LUA="$PWD/loadtest/lua"
mkdir -p "$out"
rm -f "$out"/*.json "$out"/*.txt

if ! command -v wrk > /dev/null; then
  # Try the local package lists first; refresh them only if that fails.
  apt-get install -y wrk > /dev/null 2>&1 || { apt-get update > /dev/null && apt-get install -y wrk > /dev/null; }
fi
# Default settings, except request logs at warn (one line per request would be a large file).
. loadtest/lib.sh
start_server "$port" "$out/server.log"
capacity=$(curl -fsS --max-time 5 "$base/readyz" | python3 -c 'import json,sys; print(json.load(sys.stdin)["capacity"])')
rss_kib() { awk '/^VmRSS:/ {print $2}' "/proc/$pid/status"; }
alive() { kill -0 "$pid" 2>/dev/null && curl -fsS --max-time 5 "$base/healthz" > /dev/null; }
echo "server pid $pid on $base, pool capacity $capacity, rss $(rss_kib) KiB"

# scenario NAME CONNECTIONS SECONDS SCRIPT URL: one bounded wrk run, JSON to $out/NAME.json,
# then the server's liveness and resident memory added to it.
scenario() {
  local name=$1 conns=$2 secs=$3 script=$4 url=$5
  echo "== $name: $conns connections, $secs s"
  offset=$((offset + 1000000))
  LOADTEST_OFFSET=$offset LOADTEST_SCENARIO="$name" LOADTEST_CONNECTIONS="$conns" LOADTEST_OUT="$out/$name.json" \
    timeout $((secs + 60)) wrk -t2 -c"$conns" -d"${secs}s" --timeout 30s --latency \
    -s "loadtest/lua/$script" "$url" > "$out/$name.txt"
  local ok=false
  alive && ok=true
  python3 - "$out/$name.json" "$ok" "$(rss_kib)" <<'PY'
import json, sys
path, ok, rss = sys.argv[1], sys.argv[2] == "true", int(sys.argv[3] or 0)
d = json.load(open(path))
d["server_alive_after"] = ok
d["server_rss_kib_after"] = rss
json.dump(d, open(path, "w"), indent=1)
print(f'   {d["requests_per_s"]:.0f} req/s, p50 {d["latency_ms"]["p50"]:.2f} ms, p99 {d["latency_ms"]["p99"]:.2f} ms, status {d["status"]}, alive {ok}')
PY
  $ok || { echo "server died during $name" >&2; tail -20 "$out/server.log" >&2; exit 1; }
}

offset=0
cache_entries() { curl -fsS --max-time 5 "$base/metrics" | awk '$1 == "ptc_brake_cache_entries" {print $2}'; }
hit_url="$base/predict?locomotives=1&wagons=3&load=loaded&speed_kmh=90&mu=0.2&motor=ac&notch=3"
curl -fsS --max-time 30 "$hit_url" > /dev/null   # fill the cache entry the hit scenario reads

scenario cache_hit 32 "$duration" hit.lua "$hit_url"
scenario cache_miss 8 "$duration" miss.lua "$base"
scenario mixed_dispatch 16 "$duration" mixed.lua "$base"
# 2 x 8 items fit the pool's places; at 4 x 8 the batches contend for places (a batch reserves
# one per valid item, cache hits included, or answers 503 as a whole).
scenario batch 2 "$duration" batch.lua "$base"
scenario batch_contended 4 "$duration" batch.lua "$base"
scenario overload $((4 * capacity)) "$duration" overload.lua "$base"
# Let the overload's admitted simulations drain before the soak.
for _ in $(seq 1 300); do
  [ "$(curl -fsS --max-time 5 "$base/readyz" | python3 -c 'import json,sys; print(json.load(sys.stdin)["busy_slots"])')" = 0 ] && break
  sleep 0.1
done

# Soak: the mixed pattern for $soak s, VmRSS sampled every 5 s meanwhile.
rss_log="$out/soak_rss.tsv"
: > "$rss_log"
( t0=$(date +%s); while kill -0 "$pid" 2>/dev/null && [ $(( $(date +%s) - t0 )) -le $((soak + 5)) ]; do
    echo "$(( $(date +%s) - t0 )) $(rss_kib)" >> "$rss_log"; sleep 5; done ) &
sampler=$!
entries_before=$(cache_entries)
scenario soak 16 "$soak" mixed.lua "$base"
entries_after=$(cache_entries)
kill "$sampler" 2>/dev/null || true
wait "$sampler" 2>/dev/null || true
python3 - "$out/soak.json" "$rss_log" "$entries_before" "$entries_after" <<'PY'
import json, sys
path, log = sys.argv[1], sys.argv[2]
d = json.load(open(path))
samples = [{"t_s": int(t), "rss_kib": int(r)} for t, r in (l.split() for l in open(log) if l.strip())]
d["rss_samples"] = samples
d["rss_kib_min"] = min(s["rss_kib"] for s in samples)
d["rss_kib_max"] = max(s["rss_kib"] for s in samples)
d["cache_entries_before"], d["cache_entries_after"] = int(sys.argv[3]), int(sys.argv[4])
json.dump(d, open(path, "w"), indent=1)
print(f'   rss {d["rss_kib_min"]}..{d["rss_kib_max"]} KiB over {len(samples)} samples, cache entries {sys.argv[3]} -> {sys.argv[4]}')
PY

# Server-side counters at the end, then a clean SIGTERM.
curl -fsS --max-time 5 "$base/metrics" | grep -E '^ptc_brake_(simulations_total|shed_total|cache_(hits|misses)_total|cache_entries)' > "$out/metrics.txt" || true
kill -TERM "$pid"
for _ in $(seq 1 100); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
kill -0 "$pid" 2>/dev/null && { echo "server still running 10 s after SIGTERM" >&2; exit 1; }
trap - EXIT
python3 - "$out" "$capacity" "$duration" "$soak" <<'PY'
import json, os, platform, subprocess, sys, time
out, capacity, duration, soak = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
names = ["cache_hit", "cache_miss", "mixed_dispatch", "batch", "batch_contended", "overload", "soak"]
wrk = subprocess.run(["wrk", "--version"], capture_output=True, text=True).stdout.split("\n")[0]
summary = {
    "generator": wrk.strip(), "same_machine": True, "cores": os.cpu_count(),
    "load_average_at_end": os.getloadavg(), "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    "pool_capacity": capacity, "scenario_seconds": duration, "soak_seconds": soak,
    "server_metrics_at_end": open(os.path.join(out, "metrics.txt")).read().split("\n"),
    "scenarios": {n: json.load(open(os.path.join(out, n + ".json"))) for n in names},
}
json.dump(summary, open(os.path.join(out, "summary.json"), "w"), indent=1)
print(f"loadtest: ok, summaries in {out}/")
PY
