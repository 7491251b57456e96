-- Overload: heavy uncached requests (1 SD90MAC + 150 loaded wagons, unique speed), sent over
-- 4x as many connections as the pool has places. The excess should answer 503 at once.
dofile(os.getenv("LOADTEST_LUA") .. "/common.lua")

function request()
  counter = counter + 1
  return wrk.format("POST", "/predict", json_headers, predict_body(unique_speed(40, 80), 150, 0.3, "dc", '{"notch":2}'))
end
