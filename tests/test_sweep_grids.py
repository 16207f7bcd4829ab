"""The committed experiment grids (config/sweeps/*.yaml): every run they name builds, and a
figure compares algorithms on equal terms (every algorithm of a grid gets the same env rows)."""
from collections import defaultdict

import pytest

from test_configs import ENV_ROWS
from tools.sweep_plan import expected_config, load_grid_file
from utils.config import CONFIG_DIR

GRIDS = sorted((CONFIG_DIR / "sweeps").glob("*.yaml"))
SHARED_ROWS = [*ENV_ROWS, "batch_size", "batch_size_run", "mixing_embed_dim", "hypernet_embed", "test_nepisode"]


def configs_of(grid_path):
    return [(spec, expected_config(spec)) for spec in load_grid_file(grid_path).expand()]


def test_the_paper_figures_have_grids():
    assert {p.stem for p in GRIDS} >= {"figure2", "figure3"}


@pytest.mark.parametrize("grid_path", GRIDS, ids=lambda p: p.stem)
def test_every_alg_of_a_grid_gets_the_same_env_rows(grid_path):
    rows = defaultdict(dict)
    for spec, config in configs_of(grid_path):
        rows[(spec.env, spec.seed)][spec.alg] = {k: config.get(k) for k in SHARED_ROWS}
    assert rows
    for per_alg in rows.values():
        first = next(iter(per_alg.values()))
        assert len(per_alg) >= 4 and all(r == first for r in per_alg.values()), per_alg


def test_figure2_is_the_papers_maps_and_algs_at_one_budget():
    runs = configs_of(CONFIG_DIR / "sweeps" / "figure2.yaml")
    assert {s.env for s, _ in runs} == {"smax_2s3z", "smax_3s_vs_5z", "smax_5m_vs_6m"}
    assert {c["name"] for _, c in runs} == {"diomix_quick", "ldsa", "qmix", "vdn"}
    assert {s.seed for s, _ in runs} == {0, 1, 2} and len(runs) == 36
    assert {(c["t_max"], c["train_every"], c["batch_size"], c["buffer_unit"], c["epsilon_anneal_time"])
            for _, c in runs} == {(2_000_000, 512, 32, "episode", 200_000)}


def test_figure3_runs_the_papers_full_mpe_budget():
    runs = configs_of(CONFIG_DIR / "sweeps" / "figure3.yaml")
    assert {s.env for s, _ in runs} == {"mpe_spread", "mpe_facmac_tag"} and len(runs) == 24
    assert {c["name"] for _, c in runs} == {"diomix", "ldsa", "qmix", "vdn"}
    assert {c["t_max"] for _, c in runs} == {2_050_000}
    assert {(c["train_every"], c["rnn_hidden_dim"], c["buffer_unit"]) for _, c in runs} == {(200, 64, "chunk")}
