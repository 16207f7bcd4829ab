# SMAX 25m: the smax family with a compact replay storage
base: smax
env_args:
  map_name: "25m"
buffer_obs_dtype: units            # 3000 chunks: 24.5 GiB as float32, 7.0 as uint8 codes, 0.80 as unit snapshots (obs and state rebuilt exactly; docs/performance.md)
