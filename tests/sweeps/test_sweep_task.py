"""A sweep spec's fixed token, its resume point, its claim, and how its records are judged
(without Ray: run_job runs its checks in this process)."""
import json
import multiprocessing
from contextlib import contextmanager

import pytest

from runs.layout import ResultsFolder
from runs.lock import holder_error, run_lock
from sweeps.env import NODE_ID_VAR, NODE_IP_VAR, TOKEN_VAR, node_info, token_from_env
from sweeps.plan import Grid, expected_config, find_completed, find_running, spec_token
from sweeps.task import CLAIMED_ELSEWHERE, COMPLETED_ELSEWHERE, resume_point, run_job
from test_sweep_plan import write_record
from utils.checkpoint import write_checkpoint_dir


def specs_of(results, **overrides):
    return Grid(["qmix"], ["mpe_spread"], [0, 1], {"t_max": 1000, "local_results_path": str(results),
                                                  **overrides}).expand()


def checkpoint(models, step: int, complete: bool = True) -> None:
    """A checkpoint directory of ``step`` (``complete`` false: a save cut before its manifest)."""
    write_checkpoint_dir(models, step, lambda d: (d / "learner.pt").write_bytes(b"x"), keep=0)
    if not complete:
        (models / str(step) / "checksums.sha256").unlink()


def test_tokens_are_fixed_per_spec_and_change_with_what_a_run_computes(tmp_path):
    a, b = specs_of(tmp_path)
    token = spec_token(a, expected_config(a))
    assert token.startswith("qmix_mpe_spread_seed0_") and token == spec_token(a, expected_config(a))
    assert spec_token(b, expected_config(b)) != token
    (threads,) = [s for s in specs_of(tmp_path / "elsewhere", torch_threads=4, t_max=1000) if s.seed == 0]
    assert spec_token(threads, expected_config(threads)) == token  # a resume may change these keys
    (lr,) = [s for s in specs_of(tmp_path, lr=0.01) if s.seed == 0]
    assert spec_token(lr, expected_config(lr)) != token


def test_the_resume_point_is_the_newest_complete_checkpoint_before_t_max(tmp_path):
    models = tmp_path / "models" / "token"
    assert resume_point(models, 1000) is None
    checkpoint(models, 400)
    checkpoint(models, 800)
    checkpoint(models, 900, complete=False)
    checkpoint(models, 1000)  # the final save of a run killed in its final test: not resumable
    assert resume_point(models, 1000) == models / "800"
    assert resume_point(models, 2000) == models / "1000"


def test_a_resumed_record_counts_as_the_run_it_continues(tmp_path):
    specs = specs_of(tmp_path)
    configs = {s.key: expected_config(s) for s in specs}
    resumed = write_record(tmp_path, specs[0], resume=str(tmp_path / "models" / "t" / "400"),
                           save_model_interval=50, keep_checkpoints=2)
    assert find_completed(specs, configs) == {specs[0].key: resumed}


def hold(directory, ready, release) -> None:
    with run_lock(directory):
        ready.set()
        release.wait(30)


@contextmanager
def held_by_another_process(directory):
    """The run lock of ``directory`` held by a forked process for the ``with`` block."""
    context = multiprocessing.get_context("fork")
    ready, release = context.Event(), context.Event()
    holder = context.Process(target=hold, args=(directory, ready, release))
    holder.start()
    try:
        assert ready.wait(30)
        yield
    finally:
        release.set()
        holder.join()


def test_a_held_claim_is_running_elsewhere_and_an_own_record_without_it_is_not(tmp_path):
    specs = specs_of(tmp_path)
    configs = {s.key: expected_config(s) for s in specs}
    for run_id, spec in enumerate(specs, 1):  # killed a second ago: RUNNING, fresh heartbeats
        run_dir = write_record(tmp_path, spec, status="RUNNING", run_id=run_id, heartbeat_age_s=1)
        run = json.loads((run_dir / "run.json").read_text())
        run["host"] = {"ENV": {TOKEN_VAR: spec_token(spec, configs[spec.key])}}
        (run_dir / "run.json").write_text(json.dumps(run))
    assert find_running(specs, configs) == {}
    claim = ResultsFolder(configs[specs[1].key]["local_results_path"]).claim_dir(specs[1].key)
    with held_by_another_process(claim):  # another sweep runs spec 1
        assert holder_error(claim) and list(find_running(specs, configs)) == [specs[1].key]
        job = {"key": specs[1].key, "argv": specs[1].argv(), "cwd": str(tmp_path), "log": str(tmp_path / "log"),
               "config": configs[specs[1].key], "token": "t"}
        result = run_job(job)
        assert result["outcome"] == CLAIMED_ELSEWHERE and str(claim) in result["detail"]
    assert holder_error(claim) is None
    models = ResultsFolder(tmp_path).models_dir(spec_token(specs[0], configs[specs[0].key]))
    with held_by_another_process(models):  # a resume by hand of spec 0's run
        assert list(find_running(specs, configs)) == [specs[0].key]


def test_a_task_whose_spec_completed_meanwhile_runs_nothing(tmp_path):
    (spec, _) = specs_of(tmp_path)
    config = expected_config(spec)
    done = write_record(tmp_path, spec)
    job = {"key": spec.key, "argv": spec.argv(), "cwd": str(tmp_path), "log": str(tmp_path / "log"),
           "config": config, "token": spec_token(spec, config)}
    assert run_job(job) == {"outcome": COMPLETED_ELSEWHERE, "detail": str(done)}
    assert not (tmp_path / "log").exists() and not ResultsFolder(tmp_path).models_dir(job["token"]).exists()


def test_the_sweep_environment_of_a_run(monkeypatch):
    assert token_from_env() is None and node_info() == {}
    monkeypatch.setenv(TOKEN_VAR, "qmix_mpe_spread_seed0_abc")
    monkeypatch.setenv(NODE_ID_VAR, "n1")
    monkeypatch.setenv(NODE_IP_VAR, "127.0.0.1")
    assert token_from_env() == "qmix_mpe_spread_seed0_abc"
    assert node_info() == {"node_id": "n1", "node_ip": "127.0.0.1"}
    for bad in ("../x", "a/b", ".hidden"):
        monkeypatch.setenv(TOKEN_VAR, bad)
        with pytest.raises(ValueError, match=TOKEN_VAR):
            token_from_env()
