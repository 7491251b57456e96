-- POST /predict/batch of 8 items: 6 drawn from 32 recurring requests (hits once computed) and
-- 2 new ones (misses).
dofile(os.getenv("LOADTEST_LUA") .. "/common.lua")

function request()
  counter = counter + 1
  local items = {}
  for i = 1, 6 do
    local r = (counter * 5 + i * 11) % 32
    items[#items + 1] = predict_body(40 + (r % 8) * 10, r % 4, 0.3, "ac", string.format('{"notch":%d}', r % 3 + 1))
  end
  for i = 1, 2 do
    items[#items + 1] = predict_body(unique_speed(30, 120), i, 0.3, "dc", '{"notch":2}')
  end
  return wrk.format("POST", "/predict/batch", json_headers, "[" .. table.concat(items, ",") .. "]")
end
