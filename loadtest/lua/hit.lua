-- Cache hits: the same GET /predict over and over (the run script asks it once first).
dofile(os.getenv("LOADTEST_LUA") .. "/common.lua")
