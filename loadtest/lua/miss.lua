-- Cache misses: POST /predict, every body different (speed unique per request; consist of
-- 0-5 wagons, motor and control varied).
dofile(os.getenv("LOADTEST_LUA") .. "/common.lua")

function request()
  counter = counter + 1
  local wagons = counter % 6
  local motor = (counter % 2 == 0) and "ac" or "dc"
  local control
  if counter % 4 == 0 then control = '{"mrac":{}}' else control = string.format('{"notch":%d}', counter % 3 + 1) end
  local mu = 0.15 + (counter % 5) * 0.05
  return wrk.format("POST", "/predict", json_headers, predict_body(unique_speed(30, 120), wagons, mu, motor, control))
end
