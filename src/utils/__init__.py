"""Library pieces shared by the entry points, the tools and the benchmarks."""
import warnings

# sacred 0.8.7 imports pkg_resources, whose deprecation warning would be the first line of every
# run, sweep and tool; every module of this code base that imports sacred is a utils module or
# imports one (runs/preemption.py).
warnings.filterwarnings("ignore", message="pkg_resources is deprecated", category=UserWarning)
