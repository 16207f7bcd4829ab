"""Where a run writes and who may write it, and when it may say it succeeded (issue 28): a copied or
moved results folder resumes in place, a refused second writer changes nothing (also of a sweep's run
without save_model), a second signal after the stop's checkpoint began still exits 75, an explicit resume
from an older step rewinds the run's lineage, a resume that races the live writer's pruning is told the
run is in use, and a run whose updates are all skipped fails."""
import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import sacred.run

from hardening_support import BOOTSTRAP, start_lock_holder
from main import main
import preflight
import run as run_module
from runs.builder import LoopState
import runs.checkpoints as run_checkpoints
from sweeps.env import TOKEN_VAR
from test_hardening import COUNTING, sacred_runs, trained
from utils.checkpoint import CheckpointError, checkpoint_steps, find_checkpoint

WITH_TB = [*COUNTING, "use_tensorboard=True"]


def tree_digest(root: Path) -> dict[str, str]:
    """Every folder and file under ``root`` by relative path: "folder", or the file's sha256."""
    return {str(p.relative_to(root)): "folder" if p.is_dir() else hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*"))}


def info_of_last_run(results: Path) -> dict:
    """info.json of the newest sacred run under ``results``."""
    last = max((p for p in results.glob("sacred/*/*/*") if p.name.isdigit()), key=lambda p: int(p.name))
    return json.loads((last / "info.json").read_text())


def test_a_copied_or_moved_results_folder_resumes_in_place_and_never_touches_the_original(tmp_path, capsys,
                                                                                         counting_env_cli):
    original = tmp_path / "original"
    models = trained(original, WITH_TB, 100)
    copy = tmp_path / "copy"
    shutil.copytree(original, copy)
    holder = start_lock_holder(models, tmp_path)  # the original goes on being written elsewhere
    before = tree_digest(original)
    try:
        # the original command (its local_results_path) with resume= the copy
        assert main([*WITH_TB, "t_max=200", f"local_results_path={original}",
                     f"resume={copy / 'models' / models.name}"]) == 0
    finally:
        os.kill(holder.pid, signal.SIGKILL)
        holder.wait()
    err = capsys.readouterr().err
    assert f"is in the results folder {copy}, not under local_results_path '{original}'" in err
    assert tree_digest(original) == before
    assert find_checkpoint(copy / "models" / models.name).name == "200"
    assert [run["status"] for run in sacred_runs(copy)] == ["COMPLETED", "COMPLETED"]
    assert len(list((copy / "tb_logs" / models.name).iterdir())) == 2

    moved = tmp_path / "moved"
    copy.rename(moved)
    shutil.rmtree(original)
    assert main([*WITH_TB, "t_max=300", f"local_results_path={original}",
                 f"resume={moved / 'models' / models.name / '200'}"]) == 0
    assert not original.exists() and not copy.exists()
    assert find_checkpoint(moved / "models" / models.name).name == "300"
    assert len(sacred_runs(moved)) == 3 and info_of_last_run(moved)["resumed_from"].startswith(str(moved))


@pytest.mark.parametrize("second", ["resume", "sweep token"])
def test_a_refused_second_writer_leaves_the_live_runs_files_byte_for_byte(tmp_path, capsys, monkeypatch,
                                                                          counting_env_cli, second):
    results = tmp_path / "results"
    monkeypatch.setenv(TOKEN_VAR, "swept_run")  # the live run is a sweep's, its token fixed
    models = trained(results, WITH_TB, 100)
    holder = start_lock_holder(models, tmp_path)
    before = tree_digest(results)
    try:
        extra = ["t_max=200", f"resume={models}"] if second == "resume" else ["t_max=100"]
        assert main([*WITH_TB, f"local_results_path={results}", *extra]) == 2
        assert f"{models} is in use by another run (pid {holder.pid}" in capsys.readouterr().err
    finally:
        os.kill(holder.pid, signal.SIGKILL)
        holder.wait()
    assert tree_digest(results) == before


HOLDER_OF = """
import runpy, sys
runpy.run_path(sys.argv[1])
from runs.lock import holder_error
print(holder_error(sys.argv[2]))
"""


def test_a_sweep_run_without_save_model_holds_its_lock_and_a_second_one_is_refused(tmp_path, capsys, monkeypatch,
                                                                                  counting_env_cli):
    results = tmp_path / "results"
    monkeypatch.setenv(TOKEN_VAR, "swept_run")  # no checkpoints, but the spec's tb_logs/<token> and records
    args = [*WITH_TB, "save_model=False", "t_max=100", f"local_results_path={results}"]
    models = results / "models" / "swept_run"
    collect, seen = run_module.collect, []

    def collect_and_ask_another_process(job):  # what a second process sees while the run lives
        if not seen:
            seen.append(subprocess.run([sys.executable, "-c", HOLDER_OF, str(BOOTSTRAP), str(models)],
                                       capture_output=True, text=True, check=True).stdout)
        collect(job)

    monkeypatch.setattr(run_module, "collect", collect_and_ask_another_process)
    assert main(args) == 0
    assert seen and f"{models} is in use by another run (pid {os.getpid()}" in seen[0]
    assert os.listdir(models) == [".lock"]  # the lock only: no checkpoint

    monkeypatch.setattr(run_module, "collect", collect)
    holder = start_lock_holder(models, tmp_path)
    before = tree_digest(results)
    try:
        assert main(args) == 2
        assert f"{models} is in use by another run (pid {holder.pid}" in capsys.readouterr().err
    finally:
        os.kill(holder.pid, signal.SIGKILL)
        holder.wait()
    assert tree_digest(results) == before and len(sacred_runs(results)) == 1


def signal_self(signum: int) -> None:
    """Deliver ``signum`` to this process; its Python handler runs before the next line does."""
    os.kill(os.getpid(), signum)


@pytest.mark.parametrize("moment,code", [("in the iteration", 128 + signal.SIGINT),
                                         ("during the stop's checkpoint", 75),
                                         ("just after the stop's checkpoint", 75),
                                         ("while sacred records the stop", 75)])
def test_a_second_signal_after_the_stops_checkpoint_began_still_exits_75(tmp_path, capsys, monkeypatch,
                                                                        counting_env_cli, moment, code):
    collect, write_checkpoint_dir, stop_heartbeat = run_module.collect, run_checkpoints.write_checkpoint_dir, \
        sacred.run.Run._stop_heartbeat

    def collect_then_signal(job):  # SIGTERM once, at t_env 40 (and at once a second signal)
        collect(job)
        if job.runner.t_env == 40:
            signal_self(signal.SIGTERM)
            if moment == "in the iteration":
                signal_self(signal.SIGINT)

    def write_with_signal(models_dir, t_env, write, *args, **kwargs):
        def write_then_signal(directory):
            write(directory)
            if moment == "during the stop's checkpoint":
                signal_self(signal.SIGINT)
        path = write_checkpoint_dir(models_dir, t_env, write_then_signal, *args, **kwargs)
        if moment == "just after the stop's checkpoint":
            signal_self(signal.SIGINT)
        return path

    def signal_then_stop_heartbeat(sacred_run):  # sacred waits up to 2 s for its heartbeat thread here
        if moment == "while sacred records the stop":
            signal_self(signal.SIGINT)
        stop_heartbeat(sacred_run)

    monkeypatch.setattr(run_module, "collect", collect_then_signal)
    monkeypatch.setattr(run_checkpoints, "write_checkpoint_dir", write_with_signal)
    monkeypatch.setattr(sacred.run.Run, "_stop_heartbeat", signal_then_stop_heartbeat)
    results = tmp_path / "results"
    # save_model_interval past t_max: the only checkpoint is the stop's, at t_env 40
    assert main([*COUNTING, "t_max=1000", "save_model_interval=5000", f"local_results_path={results}"]) == code
    (record,) = sacred_runs(results)
    assert record["status"] == "INTERRUPTED"
    (models,) = (results / "models").iterdir()
    if code == 75:
        assert f"stopped by SIGTERM at t_env 40; resume with resume={models / '40'}" in capsys.readouterr().err
        assert find_checkpoint(models).name == "40"
    else:
        assert "aborted by a second SIGINT" in capsys.readouterr().err and not checkpoint_steps(models)


def test_an_explicit_resume_from_an_older_step_rewinds_the_run_to_it(tmp_path, capsys, counting_env_cli):
    results = tmp_path / "results"
    base = [*COUNTING, "save_model_interval=40", "keep_checkpoints=2", f"local_results_path={results}"]
    assert main([*base, "t_max=120"]) == 0  # checkpoints at 40, 80 and 120; the newest two kept
    (models,) = (results / "models").iterdir()
    assert checkpoint_steps(models) == [80, 120]
    capsys.readouterr()

    assert main([*base, "t_max=100", f"resume={models / '80'}"]) == 0  # its one new checkpoint: 100
    assert f"its newer checkpoints 120 are superseded: moved to {models / 'superseded' / '1_after_80'}" in \
        capsys.readouterr().err
    assert checkpoint_steps(models) == [80, 100]  # rotation kept the step resumed from, not the old 120
    assert checkpoint_steps(models / "superseded" / "1_after_80") == [120]
    assert main([*base, "t_max=140", f"resume={models}"]) == 0  # the run's latest is the rewound lineage's
    assert info_of_last_run(results)["resumed_from"] == str(models.resolve() / "100")


def test_a_resume_racing_the_live_writers_pruning_is_told_the_run_is_in_use(tmp_path, capsys, monkeypatch,
                                                                            counting_env_cli):
    results = tmp_path / "results"
    models = trained(results, [*COUNTING, "save_model_interval=20"], 100)
    check_fits_model = preflight.check_fits_model

    def pruned_meanwhile(config, path):  # the live writer's rotation deletes the checkpoint under the checks
        shutil.rmtree(path)
        check_fits_model(config, path)

    holder = start_lock_holder(models, tmp_path)
    try:
        monkeypatch.setattr(preflight, "check_fits_model", pruned_meanwhile)
        assert main([*COUNTING, "save_model_interval=20", "t_max=200", f"local_results_path={results}",
                     f"resume={models / '20'}"]) == 2
        err = capsys.readouterr().err
        assert f"is in use by another run (pid {holder.pid}" in err and "not found" not in err
        # already pruned before the resume looked (its path is gone)
        assert main([*COUNTING, "save_model_interval=20", "t_max=200", f"local_results_path={results}",
                     f"resume={models / '20'}"]) == 2
        err = capsys.readouterr().err
        assert f"is in use by another run (pid {holder.pid}" in err and "does not exist" not in err
    finally:
        os.kill(holder.pid, signal.SIGKILL)
        holder.wait()
    assert len(sacred_runs(results)) == 1


def test_a_resume_through_a_symlinked_models_folder_keeps_its_results_folder(tmp_path):
    from runs.checkpoints import resumed_results_path

    step = tmp_path / "bigdisk" / "diomix_models" / "tok" / "100"
    step.mkdir(parents=True)
    results = tmp_path / "results"
    results.mkdir()
    (results / "models").symlink_to(tmp_path / "bigdisk" / "diomix_models")
    checkpoint = step.resolve()  # as find_checkpoint returns it
    # the command line's results folder holds it (through the link): kept as given
    assert resumed_results_path(str(results / "models" / "tok"), checkpoint, str(results)) == str(results)
    # another local_results_path: the results folder of the path as written, not the link's target
    assert resumed_results_path(str(results / "models" / "tok" / "100"), checkpoint, "elsewhere") == str(results)
    with pytest.raises(CheckpointError, match=r"is not in a <results>/models/<token>/<t_env>/ folder"):
        resumed_results_path(str(step), checkpoint, "elsewhere")


def failure_line(err: str) -> str:
    """The ``run failed: ...`` line of a run's stderr."""
    (line,) = (line for line in err.splitlines() if line.startswith("run failed: "))
    return line


def test_a_run_whose_updates_are_all_skipped_fails_and_its_resume_fails_at_the_same_update(tmp_path, capsys,
                                                                                          counting_env_cli):
    from runs.checkpoints import MAX_SKIPPED_IN_A_ROW, checkpoint_problem, last_good_checkpoint

    results = tmp_path / "results"
    # one AdamW step at lr 1e30 leaves finite weights whose every later loss overflows: each is skipped
    base = [*COUNTING, "t_max=2000", "lr=1e30", "skip_nonfinite_updates=True", "save_model_interval=20",
            f"local_results_path={results}"]
    assert main(base) == 1
    err = capsys.readouterr().err
    failure = failure_line(err)
    assert f"SkippedUpdatesError: skip_nonfinite_updates skipped {MAX_SKIPPED_IN_A_ROW} gradient updates in a row " \
           f"(the limit, MAX_SKIPPED_IN_A_ROW), the last at t_env " in failure and "; last good checkpoint: " in failure
    (run,) = sacred_runs(results)
    assert run["status"] == "FAILED"
    first_skip = int(next(line for line in err.splitlines() if "skipping the update at t_env " in line)
                     .split("skipping the update at t_env ")[1].split(":")[0])
    failed_at = int(failure.split("the last at t_env ")[1].split(" ")[0])
    named = Path(failure.split("; last good checkpoint: ")[1])
    models = named.parent
    # the named one is the newest good one, written before the first skipped update; none after it is good
    assert named == last_good_checkpoint(models) and int(named.name) < first_skip < failed_at
    assert all(checkpoint_problem(models / str(step)) for step in checkpoint_steps(models) if step >= first_skip)

    # the count of skipped updates is resumed: a resume from within the stretch fails at the same update
    middle = next(step for step in checkpoint_steps(models) if first_skip < step < failed_at)
    assert main([*base, f"resume={models / str(middle)}"]) == 1
    assert failure_line(capsys.readouterr().err) == failure


def test_skipped_updates_fail_the_run_only_when_max_skipped_in_a_row_are_in_a_row(tmp_path):
    from types import SimpleNamespace

    from runs.checkpoints import MAX_SKIPPED_IN_A_ROW, SkippedUpdatesError, judge_update

    job = SimpleNamespace(loop=LoopState(0, 0, 0, 0), args=SimpleNamespace(q_divergence_bound=1e5), models_dir=tmp_path)
    made, skipped = {"loss": 1.0, "q_abs_max": 1.0}, {"loss": float("nan"), "loss_td": 1.0, "q_abs_max": 1.0}
    for stats in [skipped] * (MAX_SKIPPED_IN_A_ROW - 1) + [made] + [skipped] * (MAX_SKIPPED_IN_A_ROW - 1):
        judge_update(job, stats, 7)  # an update made in between starts the count anew
    assert job.loop.skipped_in_a_row == MAX_SKIPPED_IN_A_ROW - 1 and "'loss'" in job.loop.update_problem
    with pytest.raises(SkippedUpdatesError, match=rf"skipped {MAX_SKIPPED_IN_A_ROW} gradient updates in a row .* last "
                                                  r"at t_env 7 with loss term 'loss' not finite: .*no good checkpoint"):
        judge_update(job, skipped, 7)
