"""Hardening end to end (issue 14): hostile and damaged checkpoints, signals, non-finite
networks, extending a finished run, paths, a second writer, a full or read-only disk."""
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

import run as run_module
from hardening_support import Payload, fill_disk, mounted_tmpfs, start_lock_holder
from main import main
from test_lifecycle import SRC, TINY, after, metrics_of
from utils.checkpoint import find_checkpoint, write_manifest

# chunks of one 5-step episode, so that even t_max=100 can train (preflight.check_can_train refuses runs that cannot)
COUNTING = ["--config=qmix", "--env-config=counting", "with", *TINY, "chunk_length=5"]
MPE = ["--config=qmix", "--env-config=mpe_spread", "with", *TINY]


def sacred_runs(results: Path) -> list[dict]:
    """run.json of every sacred run under ``results``, by id."""
    runs = sorted((p for p in results.glob("sacred/*/*/*") if p.name.isdigit()), key=lambda p: int(p.name))
    return [json.loads((run / "run.json").read_text()) for run in runs]


def trained(results: Path, base: list[str], t_max: int) -> Path:
    """Train ``base`` to ``t_max`` into ``results``; the run's models/<token> directory."""
    assert main([*base, f"t_max={t_max}", f"local_results_path={results}"]) == 0
    (models,) = (results / "models").iterdir()
    return models


@pytest.mark.parametrize("target,mode", [("state.pt", "resume"), ("state.pt", "rejected resume"),
                                         ("learner.pt", "resume"), ("learner.pt", "evaluate"),
                                         ("learner.pt", "render_replay")])
def test_a_malicious_checkpoint_is_refused_with_exit_2_and_its_payload_never_runs(tmp_path, capsys, target, mode):
    results = tmp_path / "results"
    models = trained(results, MPE, 100)
    checkpoint = find_checkpoint(models)
    marker = tmp_path / "payload_ran"
    torch.save({"agent": Payload(marker)}, checkpoint / target)
    write_manifest(checkpoint)  # an attacker rewrites the checksums too
    runs_before = sacred_runs(results)
    base = [*MPE, f"local_results_path={results}"]
    if mode == "render_replay":
        from tools.render_replay import main as render_main
        code = render_main([*base, "t_max=100", f"checkpoint_path={models}"])
    else:
        extra = {"resume": ["t_max=200", f"resume={models}"], "rejected resume": ["t_max=200", "lr=0.5", f"resume={models}"],
                 "evaluate": ["t_max=100", "evaluate=True", f"checkpoint_path={models}"]}[mode]
        code = main([*base, *extra])
    assert code == 2
    assert not marker.exists()
    if mode != "rejected resume":
        assert f"refused checkpoint {checkpoint / target}: it holds pickled objects" in capsys.readouterr().err
    assert sacred_runs(results) == runs_before


def test_flipped_bytes_in_a_checkpoint_exit_2_naming_the_file(tmp_path, capsys):
    results = tmp_path / "results"
    models = trained(results, MPE, 100)
    checkpoint = find_checkpoint(models)
    base = [*MPE, f"local_results_path={results}"]
    for target, extra in (("learner.pt", ["t_max=100", "evaluate=True", f"checkpoint_path={models}"]),
                          ("state.pt", ["t_max=200", f"resume={models}"])):
        original = (checkpoint / target).read_bytes()
        flipped = bytearray(original)
        flipped[len(flipped) // 2] ^= 0x01
        (checkpoint / target).write_bytes(bytes(flipped))
        assert main([*base, *extra]) == 2
        assert f"checkpoint file {checkpoint / target} is corrupt" in capsys.readouterr().err
        (checkpoint / target).write_bytes(original)
    assert main([*base, "t_max=200", f"resume={models}"]) == 0


def start_training(results: Path, t_max: int, log: Path) -> subprocess.Popen:
    """``python src/main.py`` of the tiny MPE run in its own process, output to ``log``."""
    with open(log, "w") as out:
        return subprocess.Popen([sys.executable, str(SRC / "main.py"), *MPE, f"t_max={t_max}", "seed=5",
                                 f"local_results_path={results}"], cwd=SRC.parent, stdout=out, stderr=subprocess.STDOUT)


def wait_for_checkpoint(results: Path, proc: subprocess.Popen) -> None:
    deadline = time.time() + 300
    while time.time() < deadline and proc.poll() is None:
        if any(p.name.isdigit() for p in results.glob("models/*/*")):
            return
        time.sleep(0.02)
    raise AssertionError("the run never wrote a checkpoint")


@pytest.mark.slow
@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT, signal.SIGHUP])
def test_a_signal_finishes_the_step_checkpoints_and_exits_75(tmp_path, signum):
    results = tmp_path / "results"
    proc = start_training(results, 10**6, tmp_path / "log")
    wait_for_checkpoint(results, proc)
    os.kill(proc.pid, signum)
    assert proc.wait(timeout=120) == 75, (tmp_path / "log").read_text()[-2000:]
    (run,) = sacred_runs(results)
    assert run["status"] == "INTERRUPTED"
    log = (tmp_path / "log").read_text()
    newest = find_checkpoint(next((results / "models").iterdir()))
    assert f"stopped by {signum.name} at t_env {newest.name}; resume with resume={newest}" in log


@pytest.mark.slow
def test_a_preempted_run_resumes_bit_for_bit(tmp_path):
    assert main([*MPE, "t_max=2000", "seed=5", f"local_results_path={tmp_path / 'a'}"]) == 0
    (straight,) = metrics_of(tmp_path / "a")
    results = tmp_path / "b"
    proc = start_training(results, 2000, tmp_path / "log")
    wait_for_checkpoint(results, proc)
    os.kill(proc.pid, signal.SIGTERM)
    assert proc.wait(timeout=120) == 75
    checkpoint = find_checkpoint(next((results / "models").iterdir()))
    assert int(checkpoint.name) < 2000
    assert main([*MPE, "t_max=2000", "seed=5", f"local_results_path={results}", f"resume={checkpoint}"]) == 0
    step = int(checkpoint.name)
    assert after(metrics_of(results)[-1], step) == after(straight, step) and after(straight, step)["test_return_mean"]


@pytest.mark.slow
def test_a_second_signal_aborts_at_once(tmp_path):
    results = tmp_path / "results"
    proc = start_training(results, 10**6, tmp_path / "log")
    wait_for_checkpoint(results, proc)
    os.kill(proc.pid, signal.SIGTERM)
    os.kill(proc.pid, signal.SIGHUP)  # both handled before the iteration can end
    assert proc.wait(timeout=120) in (128 + signal.SIGTERM, 128 + signal.SIGHUP)
    assert "aborted by a second" in (tmp_path / "log").read_text()
    (run,) = sacred_runs(results)
    assert run["status"] == "INTERRUPTED"


@pytest.mark.slow
def test_extending_a_finished_run_equals_a_run_with_the_higher_t_max(tmp_path):
    base = [*MPE, "seed=2"]
    assert main([*base, "t_max=1000", f"local_results_path={tmp_path / 'straight'}"]) == 0
    (straight,) = metrics_of(tmp_path / "straight")
    models = trained(tmp_path / "short", base, 600)  # finishes between two save_model_interval saves
    assert main([*base, "t_max=1000", f"local_results_path={tmp_path / 'short'}", f"resume={models}"]) == 0
    extended = metrics_of(tmp_path / "short")[-1]
    assert after(extended, 600) == after(straight, 600) and after(straight, 600)["test_return_mean"]


@pytest.mark.parametrize("skip", [False, True])
def test_non_finite_networks_fail_the_run_and_are_never_checkpointed(tmp_path, capsys, counting_env_cli, skip):
    results = tmp_path / "results"
    # a checkpoint every iteration: one falls after the update that overflows the weights (its own
    # loss still finite) and before the next loss, which the loss check alone would save
    code = main([*COUNTING, "t_max=2000", "optimizer=rmsprop", "lr=1e38", "save_model_interval=20",
                 f"skip_nonfinite_updates={skip}", f"local_results_path={results}"])
    assert code == 1
    err = capsys.readouterr().err
    models = next((results / "models").iterdir())
    last_good = find_checkpoint(models)
    assert "network tensor '" in err and "is not finite at t_env" in err and f"last good checkpoint: {last_good}" in err
    (run,) = sacred_runs(results)
    assert run["status"] == "FAILED"
    for checkpoint in (p for p in models.iterdir() if p.name.isdigit()):
        states = torch.load(checkpoint / "learner.pt", weights_only=True)
        for name in ("agent", "mixer", "target_agent", "target_mixer"):
            assert all(torch.isfinite(t).all() for t in states[name].values()), checkpoint


def largest_weight(checkpoint: Path) -> float:
    """The largest |value| of any network tensor in a checkpoint's learner.pt (NaN when one is not finite)."""
    states = torch.load(checkpoint / "learner.pt", weights_only=True)
    tensors = [t for name, state in states.items() if isinstance(state, dict) and name != "optimiser"
               for t in state.values() if torch.is_tensor(t) and t.is_floating_point() and t.numel()]
    return max(float("nan") if not torch.isfinite(t).all() else t.abs().max().item() for t in tensors)


def test_a_diverged_run_names_an_earlier_sane_checkpoint_that_trains_again(tmp_path, capsys, counting_env_cli):
    from runs.checkpoints import PARAMETER_BOUND

    results = tmp_path / "results"
    # one AdamW step at lr 1e30 moves every weight by ~1e30 (finite); a checkpoint every iteration
    # saves that state before the next update's loss overflows
    assert main([*COUNTING, "t_max=2000", "lr=1e30", "save_model_interval=20", f"local_results_path={results}"]) == 1
    (failure,) = (line for line in capsys.readouterr().err.splitlines() if line.startswith("run failed: "))
    assert "is not finite at t_env" in failure and "; last good checkpoint: " in failure
    named = Path(failure.split("; last good checkpoint: ")[1])
    models = named.parent
    diverged = find_checkpoint(models)
    assert int(named.name) < int(diverged.name) and largest_weight(diverged) > PARAMETER_BOUND
    assert largest_weight(named) <= PARAMETER_BOUND
    assert json.loads((diverged / "health.json").read_text())["good"] is False

    # a warm start from it with a sane lr (the optimiser takes this lr, not the checkpoint's) trains
    warm = tmp_path / "warm"
    assert main([*COUNTING, "lr=0.001", f"checkpoint_path={named}", f"t_max={int(named.name) + 300}",
                 "learner_log_interval=0", f"local_results_path={warm}"]) == 0
    (run_dir,) = (p for p in (warm / "sacred").glob("*/*/*") if p.name.isdigit())
    losses = json.loads((run_dir / "metrics.json").read_text())["loss"]["values"]
    assert len(losses) >= 3 and all(math.isfinite(v) for v in losses)


def test_checkpoints_after_a_diverging_update_are_not_good_and_the_good_one_is_kept(tmp_path, counting_env_cli):
    from runs.checkpoints import last_good_checkpoint

    results = tmp_path / "results"
    # every update's max |Q_tot| exceeds the bound: the learner only warns, the run goes on
    assert main([*COUNTING, "t_max=100", "q_divergence_bound=1e-9", "save_model_interval=20", "keep_checkpoints=2",
                 f"local_results_path={results}"]) == 0
    (models,) = (results / "models").iterdir()
    # updates at t_env 60 and 100 (train_every 50); 80 follows the update of 60
    assert sorted(int(p.name) for p in models.iterdir() if p.name.isdigit()) == [40, 80, 100]
    assert last_good_checkpoint(models) == models.resolve() / "40"
    problem = json.loads((models / "80" / "health.json").read_text())["problem"]
    assert "the last update (t_env 60) had max |Q_tot|" in problem and "q_divergence_bound" in problem


def test_resuming_a_warm_started_run_needs_no_source(tmp_path, counting_env_cli):
    source = trained(tmp_path / "a", COUNTING, 100)
    warm = [*COUNTING, f"checkpoint_path={source}", f"local_results_path={tmp_path / 'b'}"]
    assert main([*warm, "t_max=200"]) == 0
    (models,) = (tmp_path / "b" / "models").iterdir()
    shutil.rmtree(tmp_path / "a")
    assert main([*warm, "t_max=300", f"resume={models}"]) == 0
    assert find_checkpoint(models).name == "300"


def test_bad_values_paths_and_names_exit_2(tmp_path, capsys, monkeypatch, counting_env_cli):
    results = tmp_path / "results"
    base = [*COUNTING, f"local_results_path={results}"]
    assert main([*base, "name=exp/a", "t_max=100"]) == 2
    assert "config key 'name' = 'exp/a' must be a plain name" in capsys.readouterr().err
    assert main(["--config=../default", "--env-config=counting", "with", f"local_results_path={results}"]) == 2
    assert "--config = '../default' must be a plain name" in capsys.readouterr().err
    assert main([*base, "train_every=0"]) == 2  # it used to spin at 100 % CPU forever
    assert "config key 'train_every' = 0 is out of range: allowed [1, inf)" in capsys.readouterr().err
    assert not results.exists()

    models = trained(results, COUNTING, 100)
    monkeypatch.chdir(models / "100")
    assert main([*base, "t_max=200", "resume=."]) == 0  # the token comes from the resolved path
    assert sorted(os.listdir(results / "models")) == [models.name] and find_checkpoint(models).name == "200"
    monkeypatch.chdir(tmp_path)
    runs_before = sacred_runs(results)

    (models / "200").rename(models / "mybest")
    assert main([*base, "t_max=300", f"resume={models / 'mybest'}"]) == 2
    assert "is not named by its env step" in capsys.readouterr().err
    (models / "mybest").rename(models / "200")
    config_file = models / "200" / "config.json"
    config_text = config_file.read_bytes()
    for content, expected in ((b"[1, 2]", "must hold a JSON object of config keys, got list"),
                              (b'{"lr": "\xff"}', "cannot read")):
        config_file.write_bytes(content)
        write_manifest(models / "200")
        assert main([*base, "t_max=300", f"resume={models}"]) == 2
        err = capsys.readouterr().err
        assert expected in err and str(config_file) in err
    config_file.write_bytes(config_text)
    write_manifest(models / "200")
    (models / "200" / "learner.pt").unlink()
    assert main([*base, "t_max=300", f"resume={models / '200'}"]) == 2
    assert "/200 is incomplete: learner.pt missing" in capsys.readouterr().err
    assert sacred_runs(results) == runs_before


def test_a_second_writer_of_a_run_is_refused_with_exit_2(tmp_path, capsys, counting_env_cli):
    results = tmp_path / "results"
    models = trained(results, COUNTING, 100)
    holder = start_lock_holder(models, tmp_path)
    try:
        assert main([*COUNTING, "t_max=200", f"local_results_path={results}", f"resume={models}"]) == 2
        assert f"is in use by another run (pid {holder.pid}" in capsys.readouterr().err
        assert len(sacred_runs(results)) == 1
    finally:
        os.kill(holder.pid, signal.SIGKILL)
        holder.wait()
    assert main([*COUNTING, "t_max=200", f"local_results_path={results}", f"resume={models}"]) == 0


def test_a_full_disk_fails_the_run_cleanly(tmp_path, capsys, counting_env_cli):
    results = tmp_path / "results"
    results.mkdir()
    with mounted_tmpfs(tmp_path / "tiny", size_kib=16) as disk:
        (results / "models").symlink_to(disk)
        assert main([*COUNTING, "t_max=100", f"local_results_path={results}"]) == 1
        err = capsys.readouterr().err
        (models,) = disk.iterdir()
        assert f"cannot write checkpoint {results / 'models' / models.name / '.100.tmp'}" in err
        assert "no space left on device; removed the partial" in err
        assert os.listdir(models) == [".lock"]  # no partial checkpoint left behind
    (run,) = sacred_runs(results)
    assert run["status"] == "FAILED" and "no space left on device" in run["fail_trace"][-1]


def test_a_read_only_results_folder_is_refused_before_training(tmp_path, capsys, counting_env_cli):
    results = tmp_path / "results"
    with mounted_tmpfs(results / "models", size_kib=64, readonly=True):
        assert main([*COUNTING, "t_max=100", f"local_results_path={results}"]) == 2
        assert f"results folder {results / 'models'} is not writable: Read-only file system" in capsys.readouterr().err
    assert sacred_runs(results) == []


def test_an_already_full_disk_is_refused_before_anything_is_written(tmp_path, capsys, counting_env_cli):
    with mounted_tmpfs(tmp_path / "results", size_kib=64) as results:
        fill_disk(results)  # an empty probe file would still fit: only its inode is new
        assert main([*COUNTING, "t_max=100", f"local_results_path={results}"]) == 2
        assert f"results folder {results} is not writable: No space left on device" in capsys.readouterr().err
        assert os.listdir(results) == ["filler"]


def test_a_full_disk_under_the_whole_results_folder_never_leaves_a_cut_record(tmp_path, monkeypatch,
                                                                             counting_env_cli):
    def fill_then_train(job):  # the disk fills up (another run, a log) once sacred's first records exist
        fill_disk(results)
        return train(job)

    train = run_module.train
    monkeypatch.setattr(run_module, "train", fill_then_train)
    with mounted_tmpfs(tmp_path / "results", size_kib=512) as results:
        # sacred writes metrics.json and run.json again at the end, onto the full disk
        assert main([*COUNTING, "t_max=100", f"local_results_path={results}"]) == 1
        assert not list(results.glob("models/*/.*.tmp"))
        records = list(results.glob("sacred/*/*/*/*.json"))
        assert records and all(isinstance(json.loads(p.read_text()), dict) for p in records)
        (run,) = sacred_runs(results)
        assert run["status"] == "RUNNING"  # the record before the disk filled, whole (it reads as DEAD later)
