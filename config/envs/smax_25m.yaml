# SMAX 25m: the smax family with a compact replay storage
base: smax
env_args:
  map_name: "25m"
buffer_obs_dtype: uint8            # 3000 chunks: 24.8 GiB as float32, 7.3 GiB as uint8 codes (docs/performance.md)
