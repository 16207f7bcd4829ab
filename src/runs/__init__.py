"""One training run as a library: its names, its parts built from a config, its checkpoints.

run.py (the sacred entry and the training loop), preflight.py, the tools and the benchmarks
build and restore runs through these modules.
"""
