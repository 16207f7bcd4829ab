"""End to end through the command line entry point: train, record, checkpoint, evaluate."""
import json
import os
from pathlib import Path

import pytest

from main import main

TINY = ["t_max=400", "test_interval=200", "test_nepisode=4", "batch_size_run=4", "train_every=50",
        "batch_size=4", "buffer_size=40", "log_interval=200", "runner_log_interval=100",
        "learner_log_interval=100", "save_model_interval=200", "rnn_hidden_dim=16",
        "mixing_embed_dim=8", "hypernet_embed=16", "chunk_length=16"]


def sacred_runs(results: Path) -> list[Path]:
    return sorted(p for p in (results / "sacred").glob("*/*/*") if p.name.isdigit())


@pytest.mark.slow
def test_train_writes_sacred_tensorboard_checkpoint_then_evaluate(tmp_path, alg="qmix"):
    results = tmp_path / "results"
    assert main([f"--config={alg}", "--env-config=mpe_spread", "with", *TINY, f"local_results_path={results}"]) == 0

    (run_dir,) = sacred_runs(results)
    assert run_dir.parent == results / "sacred" / "mpe_spread" / alg
    run = json.loads((run_dir / "run.json").read_text())
    assert run["status"] == "COMPLETED"
    config = json.loads((run_dir / "config.json").read_text())
    assert config["t_max"] == 400 and config["mixer"] == alg
    metrics = json.loads((run_dir / "metrics.json").read_text())
    for key in ("return_mean", "test_return_mean", "loss", "td_error_abs", "q_taken_mean", "target_mean",
                "grad_norm", "epsilon", "ep_length_mean"):
        assert key in metrics, key
    info = json.loads((run_dir / "info.json").read_text())
    assert "env_steps_per_s" not in metrics and info["timing"]["env_steps_per_s"]
    assert metrics["test_return_mean"]["steps"][-1] >= 400
    assert all(v == v for v in metrics["loss"]["values"])  # no NaN
    assert "t_env" in (run_dir / "cout.txt").read_text()

    (tb_dir,) = (results / "tb_logs").iterdir()
    assert any(f.name.startswith("events.out.tfevents") for f in tb_dir.iterdir())
    (model_dir,) = (results / "models").iterdir()
    steps = sorted(int(p.name) for p in model_dir.iterdir() if p.name.isdigit())
    assert steps[0] >= 200 and steps[-1] >= 400
    assert (model_dir / str(steps[-1]) / "learner.pt").is_file()

    assert main([f"--config={alg}", "--env-config=mpe_spread", "with", *TINY, f"local_results_path={results}",
                 "evaluate=True", f"checkpoint_path={model_dir}"]) == 0
    eval_dir = sacred_runs(results)[-1]
    eval_metrics = json.loads((eval_dir / "metrics.json").read_text())
    assert eval_metrics["test_return_mean"]["steps"] == [steps[-1]]
    assert "loss" not in eval_metrics


def test_bad_config_exits_before_anything_runs(tmp_path, capsys):
    results = tmp_path / "results"
    assert main(["--config=qmix", "--env-config=mpe_spread", "with", "lerning_rate=0.1", f"local_results_path={results}"]) == 2
    assert "unknown config key 'lerning_rate'" in capsys.readouterr().err
    assert main(["--config=qmix", "--env-config=mpe_spred"]) == 2
    assert "envs/mpe_spred.yaml" in capsys.readouterr().err
    assert main(["--config=qmix", "--env-config=mpe_spread", "with", "mixer=qmx", f"local_results_path={results}"]) == 2
    err = capsys.readouterr().err
    assert "config key 'mixer': unknown value 'qmx' (valid: " in err and "qmix, vdn" in err
    assert main(["--config=qmix", "--env-config=mpe_spread", "with", "env_args.n_agnts=3", f"local_results_path={results}"]) == 2
    assert "n_agnts" in capsys.readouterr().err
    assert not results.exists()


def test_missing_checkpoint_exits_before_anything_runs(tmp_path, capsys):
    results = tmp_path / "results"
    missing = tmp_path / "no_such_run"
    for key in ("checkpoint_path", "resume"):
        assert main(["--config=qmix", "--env-config=mpe_spread", "with", *TINY, f"local_results_path={results}",
                     "evaluate=True", f"{key}={missing}"]) == 2
        assert str(missing) in capsys.readouterr().err
    assert not results.exists()


@pytest.mark.slow
def test_qmix_trains_on_smax_3m_and_logs_win_rate(tmp_path):
    results = tmp_path / "results"
    assert main(["--config=qmix", "--env-config=smax_3m", "with", *TINY, "use_tensorboard=False",
                 "save_model=False", f"local_results_path={results}"]) == 0
    (run_dir,) = sacred_runs(results)
    assert run_dir.parent == results / "sacred" / "smax_3m" / "qmix"
    metrics = json.loads((run_dir / "metrics.json").read_text())
    assert 0.0 <= metrics["test_won_mean"]["values"][-1] <= 1.0
    assert "won_mean" in metrics and "loss" in metrics


def test_buffer_that_cannot_fit_is_refused_before_allocating(tmp_path, capsys, monkeypatch):
    import utils.memory

    monkeypatch.setattr(utils.memory, "available_memory_bytes", lambda: 50 * 2**20)
    results = tmp_path / "results"
    assert main(["--config=qmix", "--env-config=smax_3m", "with", "buffer_size=3000", f"local_results_path={results}"]) == 2
    err = capsys.readouterr().err
    assert "config key 'buffer_size': 3000 chunks need" in err and "use buffer_size <=" in err
    assert not results.exists()


def test_compact_observations_fit_where_float32_does_not_and_need_a_bounded_env(tmp_path, capsys, monkeypatch):
    import utils.memory

    # 3000 chunk rows of smax_3m (qmix): 0.44 GiB as float32, 0.20 GiB as uint8 codes (storage_bytes)
    monkeypatch.setattr(utils.memory, "available_memory_bytes", lambda: int(0.25 * 2**30))
    results = tmp_path / "results"
    base = ["--config=qmix", "--env-config=smax_3m", "with", "buffer_size=3000", f"local_results_path={results}",
            "t_max=200", "test_nepisode=1", "save_model=False", "use_tensorboard=False",
            "train_every=50", "batch_size=4"]  # a run that can train (preflight.check_can_train)
    assert main(base) == 2
    assert main([*base, "buffer_obs_dtype=uint8"]) == 0
    # 0.07 GiB as unit snapshots (obs and state rebuilt): fits where uint8 codes do not
    monkeypatch.setattr(utils.memory, "available_memory_bytes", lambda: int(0.1 * 2**30))
    assert main([*base, "buffer_obs_dtype=uint8"]) == 2
    assert main([*base, "buffer_obs_dtype=units"]) == 0
    capsys.readouterr()
    assert main(["--config=qmix", "--env-config=mpe_spread", "with", "buffer_obs_dtype=uint8"]) == 2
    assert "config key 'buffer_obs_dtype': buffer_obs_dtype 'uint8' needs an env that declares obs_bound" in capsys.readouterr().err
    assert main(["--config=qmix", "--env-config=smax_3m", "with", "buffer_obs_dtype=int4"]) == 2
    assert "must be one of ['float32', 'float16', 'uint8', 'units'], got 'int4'" in capsys.readouterr().err


def test_runs_of_one_config_started_together_get_their_own_directories(tmp_path):
    from types import SimpleNamespace

    from runs.names import run_token

    config = {"name": "qmix", "env": "mpe_spread", "env_args": {}, "seed": 0}
    assert run_token(config, SimpleNamespace(_id=5)).endswith("_r5")
    assert run_token(config, None).endswith(f"_p{os.getpid()}")
    results = tmp_path / "results"
    for _ in range(2):
        assert main(["--config=qmix", "--env-config=mpe_spread", "with", *TINY, f"local_results_path={results}"]) == 0
    tokens = sorted(p.name for p in (results / "models").iterdir())
    assert len(tokens) == 2 and tokens[0].endswith("_r1") and tokens[1].endswith("_r2")
    assert len(list((results / "tb_logs").iterdir())) == 2


def test_a_run_starts_without_warnings_and_ends_with_its_test_result(tmp_path):
    """What a newcomer sees: no deprecation warning first (sacred imports pkg_resources), the final
    checkpoint reported once, the final greedy test's return and win rate last."""
    import subprocess
    import sys

    src = Path(__file__).resolve().parents[1] / "src"
    out = subprocess.run([sys.executable, str(src / "main.py"), "--config=qmix", "--env-config=smax_3m", "with", *TINY,
                          f"local_results_path={tmp_path}"], capture_output=True, text=True, cwd=src.parent, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    lines = [line for line in (out.stdout + out.stderr).splitlines() if line.strip()]
    assert "Warning" not in lines[0] and not any("pkg_resources" in line for line in lines)
    saved = [line.split("saved checkpoint ")[1] for line in lines if "saved checkpoint " in line]
    assert saved and len(saved) == len(set(saved))
    final = next(line for line in reversed(lines) if "final greedy test" in line)
    assert f"at t_env {Path(saved[-1]).name}: return " in final and ", win rate " in final
