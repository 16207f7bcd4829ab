# SMAX 27m_vs_30m: the smax family with a compact replay storage
base: smax
env_args:
  map_name: "27m_vs_30m"
buffer_obs_dtype: uint8            # 3000 chunks: 30.4 GiB as float32, 8.9 GiB as uint8 codes (docs/performance.md)
