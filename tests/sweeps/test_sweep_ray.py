"""sweep.py end to end on a local Ray: two tiny real runs, then a re-run that skips both."""
import json

import pytest

pytest.importorskip("ray")

from sweep import main  # noqa: E402
from test_e2e_pipeline import TINY, sacred_runs  # noqa: E402


@pytest.mark.slow
def test_sweep_runs_records_and_skips_completed(tmp_path, local_ray, capsys):
    results = tmp_path / "results"
    argv = ["--config=qmix", "--env-config=mpe_spread", "--seeds=0-1", "--max-retries=1", "with", *TINY,
            "use_tensorboard=False", "save_model=False", f"local_results_path={results}"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "2 runs, 0 already completed, 0 running elsewhere, 2 to run" in out and "2/2 done, 0 running, 0 failed" in out

    run_dirs = sacred_runs(results)
    records = [json.loads((d / "config.json").read_text()) for d in run_dirs]
    assert sorted(r["seed"] for r in records) == [0, 1]
    assert all(r["t_max"] == 400 and r["torch_threads"] == 1 for r in records)
    assert all(json.loads((d / "run.json").read_text())["status"] == "COMPLETED" for d in run_dirs)
    assert len(list((results / "sweep_logs").glob("*.log"))) == 2

    assert main(argv) == 0
    assert "2 runs, 2 already completed, 0 running elsewhere, 0 to run" in capsys.readouterr().out
    assert sacred_runs(results) == run_dirs
