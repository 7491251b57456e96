#!/usr/bin/env bash
# Smoke test of the release server with plain curl: liveness, a prediction in each form, a
# problem answer, metrics, and a clean SIGTERM. Loopback only; bounded in time.
# Usage: loadtest/smoke.sh [PORT]   (builds target/release/ptc-brake if missing)
set -euo pipefail
cd "$(dirname "$0")/.."
port="${1:-18090}"
. loadtest/lib.sh
start_server "$port" /tmp/ptc-brake-smoke.log
fail() { echo "smoke: $*" >&2; cat /tmp/ptc-brake-smoke.log >&2; exit 1; }
health=$(curl -fsS --max-time 10 "$base/healthz") || fail "healthz"
[[ "$health" == *'"ok"'* ]] || fail "healthz: $health"
curl -fsS --max-time 10 "$base/readyz" > /dev/null || fail "readyz"
out=$(curl -fsS --max-time 30 -X POST "$base/predict" -H 'content-type: application/json' \
  -d @examples/requests/notch2-three-cars.json) || fail "POST /predict"
[[ "$out" == *'"stopped":true'* ]] || fail "POST /predict did not stop: $out"
cli=$("$bin" predict examples/requests/notch2-three-cars.json | python3 -c 'import json,sys; print(json.load(sys.stdin)["stopping_distance_m"])')
svc=$(echo "$out" | python3 -c 'import json,sys; print(json.load(sys.stdin)["stopping_distance_m"])')
[ "$cli" = "$svc" ] || fail "service $svc m differs from CLI $cli m"
get=$(curl -fsS --max-time 30 "$base/predict?locomotives=1&wagons=3&speed_kmh=90&mu=0.2") || fail "GET /predict"
[[ "$get" == *'"law":"mrac"'* ]] || fail "GET /predict did not run the MRAC default: $get"
code=$(curl -s -o /dev/null -w '%{http_code}' -X POST "$base/predict" -H 'content-type: application/json' \
  -d '{"consist":[{"preset":"locomotive_sd90mac"}],"initial_speed_kmh":90,"adhesion":{"constant":1.5}}')
[ "$code" = 422 ] || fail "expected 422, got $code"
metrics=$(curl -fsS --max-time 10 "$base/metrics") || fail "metrics"
[[ "$metrics" == *ptc_brake_simulations_total* ]] || fail "metrics lack ptc_brake_simulations_total"
kill -TERM "$pid"
for _ in $(seq 1 100); do
  kill -0 "$pid" 2>/dev/null || break
  sleep 0.1
done
kill -0 "$pid" 2>/dev/null && fail "server still running 10 s after SIGTERM"
trap - EXIT
echo "smoke: ok ($svc m, same as the CLI)"
