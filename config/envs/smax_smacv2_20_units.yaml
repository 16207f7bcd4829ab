# SMAX smacv2_20_units: the smax family with a compact replay storage
base: smax
env_args:
  map_name: "smacv2_20_units"
buffer_obs_dtype: uint8            # 3000 chunks: 16.0 GiB as float32, 8.5 as float16, 4.8 as uint8 codes (docs/performance.md)
