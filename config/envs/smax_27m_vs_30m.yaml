# SMAX 27m_vs_30m: the smax family with a compact replay storage
base: smax
env_args:
  map_name: "27m_vs_30m"
buffer_obs_dtype: units            # 3000 chunks: 30.1 GiB as float32, 8.5 as uint8 codes, 0.94 as unit snapshots (obs and state rebuilt exactly; docs/performance.md)
