# SMAX smacv2_20_units: the smax family with a compact replay storage
base: smax
env_args:
  map_name: "smacv2_20_units"
buffer_obs_dtype: units            # 3000 chunks: 15.8 GiB as float32, 4.6 as uint8 codes, 0.60 as unit snapshots (obs and state rebuilt exactly; docs/performance.md)
