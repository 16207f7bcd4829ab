"""DIOMIX end to end through the command line entry point, on tiny budgets."""
import csv
import json
from pathlib import Path

import pytest

from main import main
from tests_support import completed_run_metrics
from tools.plot_options import main as plot_main
from utils.logging import COMPACT_STATS

TINY = ["t_max=300", "test_interval=150", "test_nepisode=4", "batch_size_run=2", "train_every=50", "batch_size=4",
        "buffer_size=20", "save_model=False", "use_tensorboard=False", "learner_log_interval=1",
        "rnn_hidden_dim=16", "mixing_embed_dim=8", "hypernet_embed=16", "option_trace_episodes=2",
        "chunk_length=16"]
DIOMIX_STATS = ("loss", "loss_td", "loss_omega", "loss_lambda", "td_error_abs", "option_td_error_abs",
                "test_return_mean", "test_option_duration_mean", "test_option_one_step_share",
                "test_option_switch_rate", "test_option_entropy_mean")


def finished_run(results: Path, label: str, alg: str) -> dict:
    """The metrics of the one completed run, after checking its DIOMIX stats and its traces."""
    metrics = completed_run_metrics(results, label, alg, DIOMIX_STATS)
    t_max = metrics["test_return_mean"]["steps"][-1]
    (trace_dir,) = (results / "option_traces").iterdir()
    traces = sorted(trace_dir.glob("*.csv"), key=lambda p: int(p.stem))
    assert int(traces[-1].stem) == t_max
    with open(traces[-1]) as f:
        rows = list(csv.DictReader(f))
    assert {row["episode"] for row in rows} == {"0", "1"}
    assert all(0 <= int(row["option"]) < 4 for row in rows)
    assert plot_main([str(traces[-1])]) == 0
    assert (trace_dir / f"{traces[-1].stem}_ep0_option_timeline.png").is_file()
    return metrics


@pytest.mark.slow
def test_diomix_learns_the_counting_env(tmp_path, counting_env_cli):
    """2 agents earn 1 per step for action 1 over 5 steps (test return 10 at best, ~3.7 for a
    uniform policy): every option's action head that executes must learn action 1."""
    results = tmp_path / "results"
    learn = ["t_max=3000", "test_interval=1500", "epsilon_anneal_time=1000", "train_every=25", "lr=0.005"]
    assert main(["--config=diomix", "--env-config=counting", "with", *TINY, *learn, f"local_results_path={results}"]) == 0
    metrics = finished_run(results, "counting", "diomix")
    assert metrics["test_return_mean"]["values"][-1] >= 9.0
    assert json.loads(next((results / "option_traces").iterdir()).joinpath("action_names.json").read_text()) == \
        ["a0", "a1", "a2"]


@pytest.mark.slow
def test_evaluate_writes_the_option_traces_of_a_checkpoint(tmp_path, counting_env_cli):
    """``evaluate=True`` on a trained checkpoint with ``option_trace_episodes`` writes the traces
    that figures 4 and 5 are drawn from, named by the loaded step under the evaluation's token."""
    results = tmp_path / "results"
    tiny = [arg for arg in TINY if not arg.startswith(("save_model=", "option_trace_episodes="))]
    common = ["--config=diomix", "--env-config=counting", "with", *tiny, f"local_results_path={results}"]
    assert main([*common, "save_model_interval=150"]) == 0
    assert not (results / "option_traces").exists()
    (model_dir,) = (results / "models").iterdir()
    last_step = max(int(p.name) for p in model_dir.iterdir() if p.name.isdigit())

    assert main([*common, "evaluate=True", f"checkpoint_path={model_dir}", "option_trace_episodes=1"]) == 0
    (trace_dir,) = (results / "option_traces").iterdir()
    assert [p.name for p in trace_dir.glob("*.csv")] == [f"{last_step}.csv"]
    with open(trace_dir / f"{last_step}.csv") as f:
        rows = list(csv.DictReader(f))
    assert sorted((row["agent"], int(row["t"])) for row in rows) == [(a, t) for a in "01" for t in range(5)]
    assert {row["episode"] for row in rows} == {"0"}
    assert plot_main([str(trace_dir / f"{last_step}.csv")]) == 0


@pytest.mark.slow
def test_the_console_prints_a_compact_block_per_log_interval_and_every_stat_with_all(tmp_path):
    """The console of DIOMIX on SMAX: per log interval a header and one line of COMPACT_STATS (with
    the win rate and the option switch rate and duration), no per-agent stat; ``console_metrics=all``
    prints every stat. Either way sacred's metrics are the same numbers."""
    tiny = [arg for arg in TINY if not arg.startswith("option_trace_episodes=")]
    metrics, couts = {}, {}
    for view in ("compact", "all"):
        results = tmp_path / view
        assert main(["--config=diomix", "--env-config=smax_3m", "with", *tiny, "log_interval=100",
                     "runner_log_interval=100", f"console_metrics={view}", f"local_results_path={results}"]) == 0
        metrics[view] = completed_run_metrics(results, "smax_3m", "diomix", DIOMIX_STATS)
        (run_dir,) = (p for p in (results / "sacred" / "smax_3m" / "diomix").iterdir() if p.name.isdigit())
        couts[view] = (run_dir / "cout.txt").read_text().splitlines()
    assert {k: (m["steps"], m["values"]) for k, m in metrics["compact"].items()} == \
        {k: (m["steps"], m["values"]) for k, m in metrics["all"].items()}

    lines = couts["compact"]
    headers = [i for i, line in enumerate(lines) if "] t_env " in line and " env steps/s | " in line]
    assert len(headers) >= 3 and "| left -" in lines[headers[0]] and "| left -" not in lines[headers[-1]]
    labels = [label for _, label in COMPACT_STATS]
    for i in headers:  # each block: its header and one line of compact stats, in COMPACT_STATS' order
        assert lines[i + 1].startswith("  ") and (i + 2 == len(lines) or lines[i + 2].startswith("["))
        shown = [item.rsplit(" ", 1)[0] for item in lines[i + 1].strip().split(" | ")]
        assert shown == [label for label in labels if label in shown]
    assert [item.rsplit(" ", 1)[0] for item in lines[headers[-1] + 1].strip().split(" | ")] == labels
    assert not any("agent" in lines[i + 1] or "_incl_initial" in lines[i + 1] for i in headers)
    assert any("test_option_usage_agent0_option" in line for line in couts["all"])
    assert any("test_option_switch_rate_incl_initial" in line for line in couts["all"])
