"""The committed experiment grids (config/sweeps/*.yaml): every run they name builds, and a
figure compares algorithms on equal terms (every algorithm of a grid gets the same env rows)."""
from collections import defaultdict

import pytest

from sweeps.plan import expected_config, load_grid_file
from test_configs import ENV_ROWS
from utils.config import CONFIG_DIR

GRIDS = sorted((CONFIG_DIR / "sweeps").glob("*.yaml"))
SHARED_ROWS = [*ENV_ROWS, "batch_size", "batch_size_run", "mixing_embed_dim", "hypernet_embed", "test_nepisode"]


def configs_of(grid_path):
    return [(spec, expected_config(spec)) for spec in load_grid_file(grid_path).expand()]


def test_the_paper_figures_have_grids():
    assert {p.stem for p in GRIDS} >= {"figure2", "figure3"}


@pytest.mark.parametrize("grid_path", GRIDS, ids=lambda p: p.stem)
def test_every_alg_of_a_grid_gets_the_same_env_rows(grid_path):
    """A figure's grid compares the four algorithms, a study's grid one algorithm's settings: in
    both, every run of an (env, seed) gets the same env rows."""
    rows = defaultdict(dict)
    for spec, config in configs_of(grid_path):
        rows[(spec.env, spec.seed)][(spec.alg, str(spec.tags))] = {k: config.get(k) for k in SHARED_ROWS}
    assert rows
    n_algs = len({alg for per_run in rows.values() for alg, _ in per_run})
    assert n_algs == 1 or n_algs >= 4
    for per_run in rows.values():
        first = next(iter(per_run.values()))
        assert len(per_run) >= 4 and all(r == first for r in per_run.values()), per_run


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


@pytest.mark.parametrize("study, figure", [("option_study_2s3z", "figure2"), ("option_study_tag", "figure3")])
def test_the_option_studies_run_their_figures_rows_at_500k(study, figure):
    """The kappa x beta_lambda studies (docs/diomix.md): DIOMIX on the figure's rows, only the
    budget, the test cadence and the studied keys set apart."""
    runs = configs_of(CONFIG_DIR / "sweeps" / f"{study}.yaml")
    figure_rows = {(s.env, s.seed): c for s, c in configs_of(CONFIG_DIR / "sweeps" / f"{figure}.yaml")
                   if c["learner"] == "option_q_learner"}
    assert {s.seed for s, _ in runs} == {0, 1, 2} and len(runs) == 18
    assert {(c["kappa"], c["beta_lambda"]) for _, c in runs} == {(k, b) for k in (0.1, 1.0) for b in (0.01, 0.1, 1.0)}
    for spec, config in runs:
        assert config["t_max"] == 500_000 and config["option_trunk_grad"] is True
        assert config["kl_grad_scale"] == "option_mixer_slope" and config["log_diagnostics"] is True
        reference = figure_rows[(spec.env, spec.seed)]
        for key in [k for k in SHARED_ROWS if k not in ("t_max", "test_interval")]:
            assert config.get(key) == reference.get(key), key


@pytest.mark.parametrize("figure", ["figure2", "figure3"])
def test_the_committed_archives_still_hold_their_grids_baseline_runs(figure, tmp_path):
    """Archived by code that lacked keys added since (option_target, kl_grad_scale, log_diagnostics):
    QMIX, VDN and LDSA, which these keys leave as they were, still count as done."""
    from sweeps.plan import find_archived
    from runs.archive import read_archive

    grid = load_grid_file(CONFIG_DIR / "sweeps" / f"{figure}.yaml")
    grid.overrides["local_results_path"] = str(tmp_path)
    baselines = [s for s in grid.expand() if s.alg in ("qmix", "vdn", "ldsa")]
    configs = {s.key: expected_config(s) for s in baselines}
    archived = read_archive(CONFIG_DIR.parent / "docs" / "results" / f"{figure}.json")
    assert set(find_archived(baselines, configs, archived)) == set(configs) and len(configs) == 3 * len(grid.envs) * 3

