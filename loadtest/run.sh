#!/usr/bin/env bash
# Load test of the release server over loopback with wrk and examples/loadgen.rs: ten bounded
# scenarios, one JSON
# summary each in loadtest/out/ (plus summary.json with all of them). See loadtest/README.md.
# Usage: loadtest/run.sh [PORT]
# env: DURATION (s per scenario, default 10), SOAK (s, default 60), SCENARIOS (names to run,
#      space-separated, default all), SIM_WAGONS (wagons behind the locomotive in sim_bound,
#      default 29), SIM_SERIAL (serial requests timing one simulation, default 20),
#      PIN_SERVER_CPUS / PIN_WRK_CPUS (CPU lists of cache_hit_pinned's server and generator,
#      default 1 / 0).
set -euo pipefail
cd "$(dirname "$0")/.."
port="${1:-18100}"
duration="${DURATION:-10}"
soak="${SOAK:-60}"
all="cache_hit cache_hit_loadgen cache_miss sim_bound mixed_dispatch batch batch_contended overload soak cache_hit_pinned"
scenarios="${SCENARIOS:-$all}"
sim_wagons="${SIM_WAGONS:-29}"
sim_serial="${SIM_SERIAL:-20}"
pin_server="${PIN_SERVER_CPUS:-1}"
pin_wrk="${PIN_WRK_CPUS:-0}"
out=loadtest/out
export LOADTEST_LUA="$PWD/loadtest/lua" SIM_WAGONS="$sim_wagons"
mkdir -p "$out"
rm -f "$out"/*.json "$out"/*.txt "$out"/*.tsv
wanted() { [[ " $scenarios " == *" $1 "* ]]; }
for s in $scenarios; do [[ " $all " == *" $s "* ]] || { echo "unknown scenario $s (known: $all)" >&2; exit 2; }; done

if ! command -v wrk > /dev/null; then
  # Try the local package lists first; refresh them only if that fails.
  apt-get install -y wrk > /dev/null 2>&1 || { apt-get update > /dev/null && apt-get install -y wrk > /dev/null; }
fi
# Default settings, except request logs at warn (one line per request would be a large file).
. loadtest/lib.sh
loadgen=target/release/examples/loadgen
[ -x "$loadgen" ] || cargo build --release --locked --example loadgen
start_server "$port" "$out/server.log"
capacity=$(curl -fsS --max-time 5 "$base/readyz" | python3 -c 'import json,sys; print(json.load(sys.stdin)["capacity"])')
rss_kib() { awk '/^VmRSS:/ {print $2}' "/proc/$pid/status"; }
alive() { kill -0 "$pid" 2>/dev/null && curl -fsS --max-time 5 "$base/healthz" > /dev/null; }
metric() { curl -fsS --max-time 5 "$base/metrics" | awk -v m="$1" '$1 == m {print $2}'; }
pool_threads=$(metric ptc_brake_pool_threads)
echo "server pid $pid on $base, pool of $pool_threads threads, capacity $capacity, rss $(rss_kib) KiB"

# scenario NAME CONNECTIONS SECONDS SCRIPT URL [WRK_THREADS [WRK_CPUS]]: one bounded wrk run
# (2 threads unless told, pinned with taskset to WRK_CPUS if given), JSON to $out/NAME.json,
# then the server's liveness and resident memory added to it.
scenario() {
  local name=$1 conns=$2 secs=$3 script=$4 url=$5 threads=${6:-2} cpus=${7:-}
  local pin=()
  [ -n "$cpus" ] && pin=(taskset -c "$cpus")
  echo "== $name: $conns connections, $threads wrk threads${cpus:+ on CPU $cpus}, $secs s"
  offset=$((offset + 1000000))
  LOADTEST_OFFSET=$offset LOADTEST_SCENARIO="$name" LOADTEST_CONNECTIONS="$conns" LOADTEST_OUT="$out/$name.json" \
    timeout $((secs + 60)) "${pin[@]}" wrk -t"$threads" -c"$conns" -d"${secs}s" --timeout 30s --latency \
    -s "loadtest/lua/$script" "$url" > "$out/$name.txt"
  local ok=false
  alive && ok=true
  python3 - "$out/$name.json" "$ok" "$(rss_kib)" "${cpus:-}" <<'PY'
import json, os, sys
path, ok, rss, cpus = sys.argv[1], sys.argv[2] == "true", int(sys.argv[3] or 0), sys.argv[4]
d = json.load(open(path))
d["server_alive_after"] = ok
d["server_rss_kib_after"] = rss
d["wrk_cpus"] = cpus or None
d["load_average_after"] = os.getloadavg()
# Closed loop, one request in flight per connection: at most 1 if the latencies are right.
d["littles_law_ratio"] = d["latency_ms"]["mean"] / 1e3 * d["requests_per_s"] / d["connections"]
json.dump(d, open(path, "w"), indent=1)
print(f'   {d["requests_per_s"]:.0f} req/s, p50 {d["latency_ms"]["p50"]:.2f} ms, p99 {d["latency_ms"]["p99"]:.2f} ms, status {d["status"]}, alive {ok}')
PY
  $ok || { echo "server died during $name" >&2; tail -20 "$out/server.log" >&2; exit 1; }
}

# loadgen_scenario NAME CONNECTIONS SECONDS PATH [CPUS]: examples/loadgen.rs (one thread, every
# latency timed and kept; pinned to CPUS if given) GETting PATH, JSON to $out/NAME.json.
loadgen_scenario() {
  local name=$1 conns=$2 secs=$3 path=$4 cpus=${5:-}
  local pin=()
  [ -n "$cpus" ] && pin=(taskset -c "$cpus")
  echo "== $name: $conns connections, loadgen${cpus:+ on CPU $cpus}, $secs s"
  timeout $((secs + 60)) "${pin[@]}" "$loadgen" "127.0.0.1:$port" "$path" "$conns" "$secs" > "$out/$name.json"
  local ok=false
  alive && ok=true
  python3 - "$out/$name.json" "$ok" "$(rss_kib)" "${cpus:-}" "$name" <<'PY'
import json, os, sys
path, ok, rss, cpus, name = sys.argv[1], sys.argv[2] == "true", int(sys.argv[3] or 0), sys.argv[4], sys.argv[5]
d = json.load(open(path))
d.update({"scenario": name, "server_alive_after": ok, "server_rss_kib_after": rss, "generator_cpus": cpus or None,
          "load_average_after": os.getloadavg()})
json.dump(d, open(path, "w"), indent=1)
l = d["latency_ms"]
print(f'   {d["requests_per_s"]:.0f} req/s, p50 {l["p50"]:.2f} ms, p99 {l["p99"]:.2f} ms, p99.9 {l["p999"]:.2f} ms, '
      f'status {d["status"]}, errors {d["errors"]}, alive {ok}')
PY
  $ok || { echo "server died during $name" >&2; tail -20 "$out/server.log" >&2; exit 1; }
}

offset=0
hit_path="/predict?locomotives=1&wagons=3&load=loaded&speed_kmh=90&mu=0.2&motor=ac&notch=3"
curl -fsS --max-time 30 "$base$hit_path" > /dev/null   # fill the cache entry the hit scenarios read

wanted cache_hit && scenario cache_hit 32 "$duration" hit.lua "$base$hit_path"
# The same requests from examples/loadgen.rs, whose latencies are exact (wrk's here are not:
# see littles_law_ratio and loadtest/README.md).
wanted cache_hit_loadgen && loadgen_scenario cache_hit_loadgen 32 "$duration" "$hit_path"
wanted cache_miss && scenario cache_miss 8 "$duration" miss.lua "$base"

if wanted sim_bound; then
  # Uncached throughput against the engine's own speed. First SIM_SERIAL requests of the
  # sim_bound kind one at a time on the idle server, each simulation's time read from the
  # server's own simulation-time histogram (a /metrics scrape before and after each request):
  # their median is the single-simulation time (a median, so that one request disturbed by
  # other work on the machine does not move it). Then wrk keeps SIM_CONNECTIONS requests in
  # flight (one wrk thread: its speeds stay unique), and the throughput is compared with
  # pool_threads / single-simulation time.
  sims() { curl -fsS --max-time 5 "$base/metrics" | awk '$1 ~ /^ptc_brake_simulation_duration_seconds_(sum|count)\{outcome="ok"\}$/ {printf "%s ", $2}'; }
  python3 - "$base" "$sim_wagons" "$sim_serial" > "$out/sim_serial.json" <<'PY'
import json, statistics, sys, time, urllib.request
base, wagons, n = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
def simulated_s():
    for line in urllib.request.urlopen(base + "/metrics", timeout=10).read().decode().splitlines():
        if line.startswith('ptc_brake_simulation_duration_seconds_sum{outcome="ok"}'):
            return float(line.split()[1])
    return 0.0
client, server = [], []
for i in range(n):
    # Speeds between the 1e-4 km/h grid wrk's requests use: never the same cache key.
    body = {"consist": [{"preset": "locomotive_sd90mac", "count": 1}, {"preset": "wagon_loaded", "count": wagons}],
            "initial_speed_kmh": 54 + (i * 0.37 % 1) + 0.00005, "adhesion": {"constant": 0.3},
            "braking": {"motor": "dc", "control": {"notch": 2}}, "model": {"resistance": "seed"}}
    req = urllib.request.Request(base + "/predict", json.dumps(body).encode(), {"Content-Type": "application/json"})
    before = simulated_s()
    t0 = time.perf_counter()
    p = json.load(urllib.request.urlopen(req, timeout=60))
    client.append(time.perf_counter() - t0)
    server.append(simulated_s() - before)
    assert p["cache"] == "miss", p["cache"]
json.dump({"requests": n, "simulation_ms": [1e3 * x for x in server],
           "median_ms": 1e3 * statistics.median(server), "mean_ms": 1e3 * statistics.mean(server),
           "client_mean_ms": 1e3 * statistics.mean(client)}, sys.stdout)
PY
  s1=$(sims)
  scenario sim_bound "${SIM_CONNECTIONS:-$((4 * pool_threads))}" "$duration" sim.lua "$base" 1
  s2=$(sims)
  python3 - "$out/sim_bound.json" "$out/sim_serial.json" "$pool_threads" "$sim_wagons" "$s1" "$s2" <<'PY'
import json, os, sys
path, serial_path, threads, wagons = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
(sum1, n1), (sum2, n2) = ([float(x) for x in a.split()] or [0, 0] for a in sys.argv[5:7])
d = json.load(open(path))
serial = json.load(open(serial_path))
single_s = serial["median_ms"] / 1e3
loaded_s = (sum2 - sum1) / (n2 - n1)
ideal = threads / single_s
ok_per_s = d["status"].get("200", 0) / d["duration_s"]
d.update({
    "consist": f"1 SD90MAC + {wagons} loaded wagons, DC notch 2, mu 0.3, 54-55 km/h, seed resistance",
    "pool_threads": threads, "cores": os.cpu_count(),
    "serial_requests": serial["requests"], "single_simulation_ms": serial["median_ms"],
    "serial_simulation_mean_ms": serial["mean_ms"], "serial_simulation_ms": serial["simulation_ms"],
    "serial_client_mean_ms": serial["client_mean_ms"],
    "loaded_simulation_ms": 1e3 * loaded_s, "simulations_during_load": int(n2 - n1),
    "ideal_requests_per_s": ideal, "ok_requests_per_s": ok_per_s,
    # The goal: at least 0.9 of pool_threads / single-simulation time.
    "throughput_ratio": ok_per_s / ideal,
    # How busy the pool was, by the simulation time it actually spent under load.
    "pool_busy_share": ok_per_s * loaded_s / threads,
    # A simulation does not run faster beside another: the serial pass was slowed by other work.
    "serial_pass_disturbed": loaded_s < single_s,
})
json.dump(d, open(path, "w"), indent=1)
print(f'   single simulation {serial["median_ms"]:.2f} ms (median of {serial["requests"]} serial; mean '
      f'{serial["mean_ms"]:.2f}), under load {1e3 * loaded_s:.2f} ms; {ok_per_s:.1f} req/s against '
      f'{ideal:.1f} ideal: ratio {ok_per_s / ideal:.3f}')
if loaded_s < single_s:
    print("   the serial pass was disturbed (its median exceeds the loaded mean): ratio not meaningful, run again")
PY
fi

wanted mixed_dispatch && scenario mixed_dispatch 16 "$duration" mixed.lua "$base"
# 2 x 8 items fit the pool's places; at 4 x 8 the batches contend for places (a batch answers
# its cache hits first and reserves places only for its misses).
wanted batch && scenario batch 2 "$duration" batch.lua "$base"
wanted batch_contended && scenario batch_contended 4 "$duration" batch.lua "$base"
wanted overload && scenario overload $((4 * capacity)) "$duration" overload.lua "$base"
# Let the overload's admitted simulations drain before the soak.
for _ in $(seq 1 300); do
  [ "$(curl -fs --max-time 5 "$base/readyz" | python3 -c 'import json,sys; print(json.load(sys.stdin)["busy_slots"])' 2>/dev/null)" = 0 ] && break
  sleep 0.1
done

if wanted soak; then
  # Soak: the mixed pattern for $soak s, VmRSS sampled every 5 s meanwhile.
  rss_log="$out/soak_rss.tsv"
  : > "$rss_log"
  ( t0=$(date +%s); while kill -0 "$pid" 2>/dev/null && [ $(( $(date +%s) - t0 )) -le $((soak + 5)) ]; do
      echo "$(( $(date +%s) - t0 )) $(rss_kib) $(metric ptc_brake_cache_entries)" >> "$rss_log"; sleep 5; done ) &
  sampler=$!
  entries_before=$(metric ptc_brake_cache_entries)
  scenario soak 16 "$soak" mixed.lua "$base"
  entries_after=$(metric ptc_brake_cache_entries)
  kill "$sampler" 2>/dev/null || true
  wait "$sampler" 2>/dev/null || true
  python3 - "$out/soak.json" "$rss_log" "$entries_before" "$entries_after" <<'PY'
import json, sys
path, log = sys.argv[1], sys.argv[2]
d = json.load(open(path))
rows = [l.split() for l in open(log) if l.strip()]
samples = [{"t_s": int(r[0]), "rss_kib": int(r[1]), "cache_entries": int(float(r[2])) if len(r) > 2 else None} for r in rows]
d["rss_samples"] = samples
d["rss_kib_min"] = min(s["rss_kib"] for s in samples)
d["rss_kib_max"] = max(s["rss_kib"] for s in samples)
d["cache_entries_before"], d["cache_entries_after"] = int(float(sys.argv[3])), int(float(sys.argv[4]))
json.dump(d, open(path, "w"), indent=1)
print(f'   rss {d["rss_kib_min"]}..{d["rss_kib_max"]} KiB over {len(samples)} samples, cache entries {sys.argv[3]} -> {sys.argv[4]}')
PY
fi

# Server-side counters at the end, then a clean SIGTERM.
curl -fsS --max-time 5 "$base/metrics" | grep -E '^ptc_brake_(simulations_total|shed_total|cache_(hits|misses)_total|cache_entries)' > "$out/metrics.txt" || true
stop_server() {
  kill -TERM "$pid"
  for _ in $(seq 1 100); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
  if kill -0 "$pid" 2>/dev/null; then echo "server still running 10 s after SIGTERM" >&2; exit 1; fi
}
stop_server

if wanted cache_hit_pinned; then
  # The cache hits again with generator and server on separate cores: a second server pinned
  # to PIN_SERVER_CPUS (one HTTP thread per CPU of that list), loadgen pinned to PIN_WRK_CPUS,
  # 16 connections. Unpinned, the generator, the HTTP threads and anything else running take
  # turns on the same cores.
  start_server "$port" "$out/server-pinned.log" "$pin_server"
  curl -fsS --max-time 30 "$base$hit_path" > /dev/null
  taskset -c "$pin_wrk" "$loadgen" "127.0.0.1:$port" "$hit_path" 16 2 > /dev/null   # warm-up, not recorded
  loadgen_scenario cache_hit_pinned 16 "$duration" "$hit_path" "$pin_wrk"
  stop_server
fi
trap - EXIT
python3 - "$out" "$capacity" "$duration" "$soak" "$scenarios" "$pin_server" "$pin_wrk" <<'PY'
import json, os, subprocess, sys, time
out, capacity, duration, soak = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
names, pin_server, pin_wrk = sys.argv[5].split(), sys.argv[6], sys.argv[7]
wrk = subprocess.run(["wrk", "--version"], capture_output=True, text=True).stdout.split("\n")[0]
scenarios = {n: json.load(open(os.path.join(out, n + ".json"))) for n in names}
summary = {
    "generator": wrk.strip() + " (cache_hit_loadgen, cache_hit_pinned: examples/loadgen.rs)", "same_machine": True, "cores": os.cpu_count(),
    "load_average_at_end": os.getloadavg(), "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    "pool_capacity": capacity, "scenario_seconds": duration, "soak_seconds": soak,
    "pinned": {"server_cpus": pin_server, "wrk_cpus": pin_wrk} if "cache_hit_pinned" in names else None,
    "server_metrics_at_end": open(os.path.join(out, "metrics.txt")).read().split("\n"),
    "uncached_throughput_ratio": scenarios["sim_bound"]["throughput_ratio"] if "sim_bound" in names else None,
    "scenarios": scenarios,
}
json.dump(summary, open(os.path.join(out, "summary.json"), "w"), indent=1)
print(f"loadtest: ok, summaries in {out}/")
PY
