import pytest

from runs.archive import ArchivedRun, write_archive
from tools.option_study import main


def a_run(env, map_name, seed, kappa, beta_lambda, returns, switch, target="stored"):
    steps = [100, 200, 300, 400]
    metrics = {"test_return_mean": {"steps": steps, "values": returns},
               "test_won_mean": {"steps": steps, "values": [0.0] * 4},
               "test_option_switch_rate": {"steps": steps, "values": [switch] * 4},
               "test_option_duration_mean": {"steps": steps, "values": [3.0] * 4},
               "test_option_action_jsd_mean": {"steps": steps, "values": [0.5] * 4}}
    config = {"name": "diomix", "env": env, "env_args": {"map_name": map_name} if map_name else {}, "seed": seed,
              "kappa": kappa, "beta_lambda": beta_lambda, "option_target": target}
    return ArchivedRun(f"{env}{map_name}_{kappa}_{beta_lambda}_{target}_{seed}", config, metrics, f"t{seed}")


def write(tmp_path, cells):
    """``cells``: (kappa, beta_lambda, target, smax final return, tag final return, smax switch, tag switch);
    seeds 0-2 get the final return (the last 3 of 4 phases), seed 5 a huge one that must not count."""
    smax, tag = [], []
    for kappa, beta, target, r_smax, r_tag, s_smax, s_tag in cells:
        for seed in (0, 1, 2, 5):
            bump = 1000.0 if seed == 5 else float(seed - 1) * 0.01
            smax.append(a_run("smax", "2s3z", seed, kappa, beta, [0.0] + [r_smax + bump] * 3, s_smax, target))
            tag.append(a_run("mpe_facmac_tag", "", seed, kappa, beta, [-50.0] + [r_tag + bump] * 3, s_tag, target))
    paths = [write_archive(tmp_path / "a.json", smax), write_archive(tmp_path / "b.json", tag)]
    return [str(p) for p in paths]


def test_the_rule_picks_the_best_qualifying_cell_and_breaks_ties_toward_longer_options(tmp_path, capsys):
    paths = write(tmp_path, [
        (0.1, 0.01, "stored", 10.0, 100.0, 0.05, 0.2),    # score 1.0 (best on both maps)
        (0.1, 0.1, "stored", 9.8, 99.0, 0.03, 0.1),      # score 0.985: within the tie, 10x stronger
        (1.0, 1.0, "stored", 10.0, 100.0, 0.0, 0.2),     # as good as the best, but frozen on 2s3z
        (0.1, 0.01, "greedy", 12.0, 110.0, 0.05, 0.2),   # scored beside, never picked
    ])
    assert main(paths) == 0
    out = capsys.readouterr().out
    assert "winner: kappa 0.1, beta_lambda 0.1 (score 0.985)" in out
    lines = {tuple(line.split(" | ")[:3]): line for line in out.splitlines() if line.startswith("| 0.1") or line.startswith("| 1.0")}
    assert lines[("| 1.0", "1.0", "stored")].endswith("| no |")
    assert "| 1.150 |" in lines[("| 0.1", "0.01", "greedy")]  # against the stored cells' best returns
    assert main([*paths, "--tie", "0.01"]) == 0  # a narrower tie: the plain best wins
    assert "winner: kappa 0.1, beta_lambda 0.01 (score 1.000)" in capsys.readouterr().out


def test_no_qualifying_cell_is_said_and_bad_archives_are_errors(tmp_path, capsys):
    paths = write(tmp_path, [(0.1, 0.01, "stored", 10.0, 100.0, 0.0, 0.2), (1.0, 0.1, "stored", 8.0, 90.0, 0.6, 0.2)])
    assert main(paths) == 0
    assert "no cell qualifies" in capsys.readouterr().out
    assert main([str(tmp_path / "missing.json")]) == 1
    assert "no archived run" in capsys.readouterr().err
    only_smax = write(tmp_path, [(0.1, 0.01, "stored", -1.0, 100.0, 0.05, 0.2)])
    assert main(only_smax) == 1
    assert "needs it positive" in capsys.readouterr().err
