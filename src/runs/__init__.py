"""One training run as a library: its names and the layout of its results folder, its parts built
from a config, its checkpoints, its lock, its graceful stop, its sacred records and the run archive.

main.py, run.py (the sacred entry and the training loop), preflight.py, the sweeps, the tools and
the benchmarks build, restore, lock and read runs through these modules.
"""
