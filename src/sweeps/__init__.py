"""A grid of runs: its plan (specs, their keys and tokens, the completed and running ones, the
retry books), the Ray task that runs one spec, and what a sweep tells the run it launches.
src/sweep.py is the command line."""
