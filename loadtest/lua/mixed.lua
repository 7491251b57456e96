-- A dispatch pattern: 8 in 10 requests are POST /spacing over 24 recurring follower/leader
-- pairs (repeats: cache hits after the first), 1 in 10 a cached GET /predict, 1 in 10 a new
-- POST /predict (a miss).
dofile(os.getenv("LOADTEST_LUA") .. "/common.lua")

local hit_path = "/predict?locomotives=1&wagons=3&load=loaded&speed_kmh=90&mu=0.2&motor=ac&notch=3"

function request()
  counter = counter + 1
  local k = counter % 10
  if k < 8 then
    local pair = (counter * 7) % 24
    local follower = predict_body(40 + (pair % 6) * 10, pair % 4, 0.3, "ac", string.format('{"notch":%d}', pair % 3 + 1))
    local leader = predict_body(30 + (pair % 4) * 10, 2, 0.3, "dc", '{"notch":3}')
    local body = string.format('{"follower":%s,"leader":%s,"gap_m":%d,"safety_margin_m":100}', follower, leader, 300 + pair * 20)
    return wrk.format("POST", "/spacing", json_headers, body)
  elseif k == 8 then
    return wrk.format("GET", hit_path)
  else
    return wrk.format("POST", "/predict", json_headers, predict_body(unique_speed(30, 120), counter % 4, 0.25, "dc", '{"notch":2}'))
  end
end
