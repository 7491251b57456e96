-- Simulation-bound misses: POST /predict of one fixed, representative consist (1 SD90MAC +
-- $SIM_WAGONS loaded wagons, default 29: a 30-vehicle train), DC notch 2, μ 0.3, at a speed
-- unique to each request in [54, 55) km/h, so that every request is a miss and every
-- simulation costs about the same. run.sh times the same requests serially first.
dofile(os.getenv("LOADTEST_LUA") .. "/common.lua")

local wagons = tonumber(os.getenv("SIM_WAGONS") or "29")

function request()
  counter = counter + 1
  return wrk.format("POST", "/predict", json_headers, predict_body(unique_speed(54, 55), wagons, 0.3, "dc", '{"notch":2}'))
end
