-- Shared by every scenario: counts statuses per wrk thread (response hook) and, when wrk is
-- done, writes one JSON object to $LOADTEST_OUT with throughput, latency percentiles (ms),
-- socket errors and the status counts. Scenario scripts `dofile` this first.
local threads = {}
local next_id = 0

function setup(thread)
  next_id = next_id + 1
  thread:set("id", next_id)
  table.insert(threads, thread)
end

statuses = {}
counter = 0

function response(status, headers, body)
  statuses[status] = (statuses[status] or 0) + 1
end

local function ms(us) return us / 1000.0 end

function done(summary, latency, requests)
  local counts = {}
  local non2xx = 0
  for _, t in ipairs(threads) do
    local s = t:get("statuses")
    for code, n in pairs(s) do
      counts[code] = (counts[code] or 0) + n
      if code < 200 or code > 299 then non2xx = non2xx + 1 * n end
    end
  end
  local parts = {}
  for code, n in pairs(counts) do
    table.insert(parts, string.format('"%d": %d', code, n))
  end
  table.sort(parts)
  local secs = summary.duration / 1e6
  local e = summary.errors
  local out = string.format(
    '{"scenario": "%s", "connections": %s, "threads": %d, "duration_s": %.3f, ' ..
    '"requests": %d, "requests_per_s": %.1f, "bytes": %d, ' ..
    '"latency_ms": {"mean": %.3f, "stdev": %.3f, "p50": %.3f, "p90": %.3f, "p99": %.3f, "max": %.3f}, ' ..
    '"socket_errors": {"connect": %d, "read": %d, "write": %d, "timeout": %d}, ' ..
    '"non_2xx": %d, "status": {%s}}\n',
    os.getenv("LOADTEST_SCENARIO") or "?", os.getenv("LOADTEST_CONNECTIONS") or "null", #threads,
    secs, summary.requests, summary.requests / secs, summary.bytes,
    ms(latency.mean), ms(latency.stdev), ms(latency:percentile(50)), ms(latency:percentile(90)),
    ms(latency:percentile(99)), ms(latency.max),
    e.connect, e.read, e.write, e.timeout, non2xx, table.concat(parts, ", "))
  local path = os.getenv("LOADTEST_OUT")
  if path then
    local f = assert(io.open(path, "w"))
    f:write(out)
    f:close()
  end
  io.write(out)
end

-- A PredictRequest body: 1 SD90MAC plus `wagons` loaded wagons.
function predict_body(speed, wagons, mu, motor, control)
  local consist = '{"preset":"locomotive_sd90mac","count":1}'
  if wagons > 0 then
    consist = consist .. string.format(',{"preset":"wagon_loaded","count":%d}', wagons)
  end
  return string.format(
    '{"consist":[%s],"initial_speed_kmh":%.4f,"adhesion":{"constant":%.3f},' ..
    '"braking":{"motor":"%s","control":%s},"model":{"resistance":"seed"}}',
    consist, speed, mu, motor, control)
end

-- A speed no other request of this wrk run uses: per thread id and request counter, offset by
-- $LOADTEST_OFFSET so that successive scenarios do not repeat each other's speeds.
local offset = tonumber(os.getenv("LOADTEST_OFFSET") or "0")
function unique_speed(lo, hi)
  local span = math.floor((hi - lo) * 10000)
  return lo + ((offset + id * 100003 + counter) % span) / 10000.0
end

json_headers = {["Content-Type"] = "application/json"}
