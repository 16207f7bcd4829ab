"""Makes the project's modules importable, as ``import utils.config``, from a script outside src/.

``python src/main.py`` and ``python src/sweep.py`` import them without help: Python looks for
imports first in the folder of the script it runs. A script elsewhere (src/tools/*.py,
benchmarks/*.py), a Ray worker of a sweep (src/sweep.py ``remote_job``) and a test's helper
process run this file first, by its path (``runpy.run_path``), to put src/ at the head of their
import path. The tests get src/ from pytest.ini's ``pythonpath``. These two are the only places
that edit the import path, so that nothing needs an install (``pip install -e .``) to run.
"""
import sys
from pathlib import Path

SRC = str(Path(__file__).resolve().parent)

if SRC not in sys.path:  # a worker runs it once per task
    sys.path.insert(0, SRC)
