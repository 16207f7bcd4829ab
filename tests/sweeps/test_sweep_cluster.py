"""sweep.py --address against a real multi-node Ray cluster on this machine (loopback only):
runs are placed on more than one node, and a node lost mid-sweep keeps its finished run and
has its unfinished one resumed on another node."""
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

ray = pytest.importorskip("ray")

from sweeps.env import NODE_ID_VAR, TOKEN_VAR  # noqa: E402
from test_sweep_resume import RUN, SETTINGS, SWEEP  # noqa: E402

LOOPBACK = "127.0.0.1"


@pytest.fixture
def cluster(monkeypatch):
    """A head without CPUs (it runs only the sweep's driver); tests add the worker nodes. Its
    temp folder is private and short (Ray's socket paths must fit 107 characters), so that its
    address file never makes another ``ray.init()`` on this machine join the test's cluster."""
    from ray.cluster_utils import Cluster

    from ray._private import ray_constants

    temp = tempfile.mkdtemp(prefix="rc", dir="/tmp")
    monkeypatch.setenv("RAY_TMPDIR", temp)
    # Every process of the cluster, the sweep's driver and its workers included, takes the
    # loopback address as its own (else Ray publishes the machine's address, which we avoid).
    monkeypatch.setenv(ray_constants.ENABLE_RAY_CLUSTERS_ENV_VAR, "0")
    monkeypatch.setattr(ray_constants, "ENABLE_RAY_CLUSTER", False)
    made = None
    try:
        made = Cluster(initialize_head=True, head_node_args={"num_cpus": 0, "node_ip_address": LOOPBACK,
                                                             "include_dashboard": False})
        yield made
    finally:
        ray.shutdown()
        if made is not None:
            made.shutdown()
        shutil.rmtree(temp, ignore_errors=True)


def records(results: Path) -> list[tuple[Path, dict]]:
    """(run dir, run.json) of every sacred record, by run id."""
    found = []
    for path in results.glob("sacred/*/*/*/run.json"):
        try:
            found.append((path.parent, json.loads(path.read_text())))
        except (OSError, json.JSONDecodeError):
            continue  # being renamed into place
    return sorted(found, key=lambda item: int(item[0].name))


def lose_node_mid_run(cluster, doomed, results: Path, sweep: subprocess.Popen) -> tuple[list[Path], object]:
    """Once a run completed on ``doomed`` and the next one has a checkpoint there, start a
    replacement node and kill ``doomed`` (SIGKILL to its raylet and workers); returns the runs
    completed by then and the replacement node."""
    deadline = time.time() + 300
    while time.time() < deadline and sweep.poll() is None:
        runs = records(results)
        finished = [d for d, r in runs if r["status"] == "COMPLETED"]
        running = [r["host"]["ENV"][TOKEN_VAR] for _, r in runs if r["status"] == "RUNNING"]
        if finished and running and any(results.glob(f"models/{running[0]}/[0-9]*/checksums.sha256")):
            replacement = cluster.add_node(num_cpus=1, node_ip_address=LOOPBACK)
            cluster.remove_node(doomed, allow_graceful=False)
            return finished, replacement
        time.sleep(0.05)
    raise AssertionError(f"the node was never lost mid-run (sweep exit {sweep.poll()})")


@pytest.mark.slow
def test_a_sweep_on_a_cluster_survives_a_lost_node(tmp_path, cluster):
    doomed = cluster.add_node(num_cpus=1, node_ip_address=LOOPBACK)
    results = tmp_path / "results"
    argv = [*RUN, "--seeds=0-1", f"--address={cluster.address}", "--max-retries=1", "with", *SETTINGS,
            f"local_results_path={results}"]
    with open(tmp_path / "sweep.out", "w") as log:
        sweep = subprocess.Popen([sys.executable, str(SWEEP), *argv], cwd=SWEEP.parents[1], stdout=log,
                                 stderr=subprocess.STDOUT, start_new_session=True)
        try:
            (finished,), replacement = lose_node_mid_run(cluster, doomed, results, sweep)
            assert sweep.wait(timeout=300) == 0
        finally:
            if sweep.poll() is None:
                os.killpg(sweep.pid, signal.SIGKILL)
    out = (tmp_path / "sweep.out").read_text()
    # the node's death reaches the sweep as a failed Ray task, or, when the run's process is
    # killed before its worker, as that process's SIGKILL exit status
    assert ("ray task failed" in out or "exit status -9" in out) and "-> retrying (resumes from its newest checkpoint)" in out

    runs = {int(d.name): (d, r) for d, r in records(results)}
    statuses = {i: r["status"] for i, (_, r) in runs.items()}
    seeds = {i: json.loads((d / "config.json").read_text())["seed"] for i, (d, _) in runs.items()}
    # A record's info.json comes with its first heartbeat: the lost run may have died before it.
    infos = {i: json.loads((d / "info.json").read_text()) for i, (d, _) in runs.items() if (d / "info.json").is_file()}
    first = int(finished.name)
    assert infos[first]["node_id"] == doomed.node_id and infos[first]["node_ip"] == LOOPBACK
    assert [seeds[i] for i in runs if statuses[i] == "COMPLETED"].count(seeds[first]) == 1  # not run again

    lost, resumed = [i for i in runs if i != first]
    assert statuses[lost] == "RUNNING"  # killed with its node: no record update after that
    assert runs[lost][1]["host"]["ENV"][NODE_ID_VAR] == doomed.node_id
    assert statuses[resumed] == "COMPLETED" and seeds[resumed] == seeds[lost]
    assert infos[resumed]["node_id"] == replacement.node_id != doomed.node_id
    assert int(Path(infos[resumed]["resumed_from"]).name) > 0
