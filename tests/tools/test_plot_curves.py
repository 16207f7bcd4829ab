"""plot_curves.py on a fixture runs.csv: the median/percentile band and non-empty images."""
import csv

import numpy as np
import pytest

from tools.plot_curves import band, main, read_curves

COLUMNS = ["alg", "env", "map", "seed", "t_env", "metric", "value", "run", "beta_lambda"]


@pytest.fixture
def runs_csv(tmp_path):
    rows = []
    for env, map_name in (("smax", "3m"), ("mpe_spread", "")):
        for alg in ("qmix", "diomix"):
            for beta in ("0.0", "0.01"):
                for seed in range(3):
                    run = f"{env}/{alg}/{beta}/{seed}"
                    for t in (0, 100, 200):
                        rows.append({"alg": alg, "env": env, "map": map_name, "seed": seed, "t_env": t + seed,
                                     "metric": "test_return_mean", "value": t / 100 + seed, "run": run,
                                     "beta_lambda": beta})
                        rows.append({**rows[-1], "metric": "loss", "value": 1.0})
    path = tmp_path / "runs.csv"
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    return path


def test_band_interpolates_on_the_common_range():
    runs = {"a": (np.array([0.0, 10.0, 20.0]), np.array([0.0, 1.0, 2.0])),
            "b": (np.array([5.0, 15.0]), np.array([10.0, 11.0])),
            "c": (np.array([0.0, 20.0]), np.array([4.0, 4.0]))}
    steps, p25, median, p75 = band(runs)
    assert steps.tolist() == [5.0, 10.0, 15.0]
    assert median.tolist() == [4.0, 4.0, 4.0]           # a: .5 1 1.5, b: 10 10.5 11, c: 4 4 4
    assert p25.tolist() == pytest.approx([2.25, 2.5, 2.75])
    assert p75.tolist() == pytest.approx([7.0, 7.25, 7.5])


def test_read_curves_groups_by_env_and_line(runs_csv):
    curves = read_curves(runs_csv, "test_return_mean", group_by="beta_lambda", where={"alg": "diomix"})
    assert sorted(curves) == ["mpe_spread", "smax_3m"]
    assert sorted(curves["smax_3m"]) == ["diomix beta_lambda=0.0", "diomix beta_lambda=0.01"]
    steps, values = curves["smax_3m"]["diomix beta_lambda=0.0"]["smax/diomix/0.0/1"]
    assert steps.tolist() == [1.0, 101.0, 201.0] and values.tolist() == [1.0, 2.0, 3.0]
    with pytest.raises(ValueError, match="--keys option_value_loss"):
        read_curves(runs_csv, "test_return_mean", group_by="option_value_loss")


@pytest.mark.parametrize("extra", [[], ["--group-by", "beta_lambda", "--algs", "diomix"],
                                   ["--envs", "smax_3m", "--where", "beta_lambda=0.01", "--title", "fig"]])
def test_writes_png_and_pdf(runs_csv, tmp_path, capsys, extra):
    out = tmp_path / "figures" / "curves"
    assert main(["--csv", str(runs_csv), "--metric", "test_return_mean", "--out", str(out), *extra]) == 0
    png = (tmp_path / "figures" / "curves.png").read_bytes()
    pdf = (tmp_path / "figures" / "curves.pdf").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 5000
    assert pdf[:5] == b"%PDF-" and len(pdf) > 1000
    assert "curves.png" in capsys.readouterr().out


def test_unknown_env_is_an_error(runs_csv, tmp_path, capsys):
    assert main(["--csv", str(runs_csv), "--envs", "smax_8m", "--out", str(tmp_path / "x")]) == 2
    assert "smax_8m" in capsys.readouterr().err
    assert not (tmp_path / "x.png").exists()


def test_results_to_curves_in_one_command(tmp_path, capsys):
    from test_collect import SMAX_ARGS, write_run

    results = tmp_path / "results"
    for seed in range(3):
        write_run(results, seed + 1, "diomix", "smax", seed, [0.0, 1.0 + seed, 2.0], env_args=SMAX_ARGS, beta_lambda=0.1)
        write_run(results, seed + 4, "diomix", "smax", seed, [0.0, 0.5, 1.0], env_args=SMAX_ARGS, beta_lambda=0.0)
    out = tmp_path / "fig"
    assert main(["--results", str(results), "--metric", "test_return_mean", "--group-by", "beta_lambda",
                 "--out", str(out)]) == 0
    assert (results / "collected" / "runs.csv").is_file()
    assert out.with_suffix(".png").stat().st_size > 5000
    curves = read_curves(results / "collected" / "runs.csv", "test_return_mean", "beta_lambda")
    assert set(curves["smax_3m"]) == {"diomix beta_lambda=0.1", "diomix beta_lambda=0.0"}
    assert main(["--results", str(tmp_path / "empty"), "--out", str(out)]) == 2
    assert "no completed runs" in capsys.readouterr().err


def test_runs_as_a_script():
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[2] / "src" / "tools" / "plot_curves.py"
    done = subprocess.run([sys.executable, str(script), "--help"], capture_output=True, text=True)
    assert done.returncode == 0 and "--results" in done.stdout


HEADER = "alg,env,map,seed,t_env,metric,value,run\n"
ROW = "qmix,mpe_spread,,0,{t},test_return_mean,{v},mpe_spread/qmix/1\n"


@pytest.mark.parametrize(("text", "why"), [
    (HEADER + ROW.format(t=100, v=1.0) + "qmix,mpe_spread,,0,200,test_return_mean\n",
     " line 3: not the header's 8 fields"),
    (HEADER + ROW.format(t=100, v=1.0) + ROW.format(t=200, v="2.0,extra"), " line 3: not the header's 8 fields"),
    (HEADER + ROW.format(t=100, v="abc"), " line 2: value 'abc' is not a number"),
    (HEADER + ROW.format(t="", v=1.0), " line 2: t_env '' is not a number"),
    ("seed,value\n0,1.0\n", ": no column alg, env, map, t_env, metric, run: not a runs.csv of collect.py"),
    ("", ": no column alg, env, map, t_env, metric, value, run"),
], ids=["fewer fields", "more fields", "value not a number", "t_env empty", "not a runs.csv", "empty"])
def test_a_malformed_runs_csv_is_an_error_naming_the_file_and_the_line(tmp_path, capsys, text, why):
    path = tmp_path / "runs.csv"
    path.write_text(text)
    out = tmp_path / "fig"
    assert main(["--csv", str(path), "--metric", "test_return_mean", "--out", str(out)]) == 1
    assert f"plot_curves: {path}{why}" in capsys.readouterr().err
    assert not out.with_suffix(".png").exists()


def test_nan_values_draw(tmp_path):
    """collect.py writes a diverged run's NaN as nan: a number, not a malformed file."""
    path = tmp_path / "runs.csv"
    path.write_text(HEADER + ROW.format(t=100, v=1.0) + ROW.format(t=200, v="nan"))
    assert main(["--csv", str(path), "--metric", "test_return_mean", "--out", str(tmp_path / "fig")]) == 0


def test_an_archive_alone_draws_its_newest_runs_and_is_left_as_it_is(tmp_path):
    from runs.archive import ArchivedRun, write_archive
    from tools.plot_curves import archive_csv

    def a_run(seed, beta, values, start):
        config = {"name": "diomix", "env": "smax", "env_args": {"map_name": "2s3z"}, "seed": seed, "beta_lambda": beta}
        metrics = {"test_return_mean": {"steps": [0, 100, 200], "values": values}}
        return ArchivedRun(f"diomix_smax_2s3z_seed{seed}_{beta}_{start}", config, metrics, f"2026-12-22T1{start}:00:00")

    # seed 0 of beta 0.01 was re-run: only its newer record (values 5) may be drawn, as collect tabulates it
    runs = [a_run(0, 0.01, [1.0, 1.0, 1.0], 1), a_run(0, 0.01, [5.0, 5.0, 5.0], 2), a_run(0, 0.0, [2.0, 2.0, 2.0], 3)]
    archive = write_archive(tmp_path / "grid.json", runs)
    before = archive.read_bytes()
    lines = read_curves(archive_csv(archive, ["beta_lambda"], tmp_path), "test_return_mean", "beta_lambda")["smax_2s3z"]
    assert {label: list(runs) for label, runs in lines.items()} == {
        "diomix beta_lambda=0.01": ["diomix_smax_2s3z_seed0_0.01_2"], "diomix beta_lambda=0.0": ["diomix_smax_2s3z_seed0_0.0_3"]}
    assert list(lines["diomix beta_lambda=0.01"]["diomix_smax_2s3z_seed0_0.01_2"][1]) == [5.0, 5.0, 5.0]
    assert main(["--archive", str(archive), "--group-by", "beta_lambda", "--out", str(tmp_path / "fig")]) == 0
    assert (tmp_path / "fig.png").stat().st_size > 0 and archive.read_bytes() == before
    with pytest.raises(SystemExit):
        main(["--archive", str(archive), "--results", str(tmp_path), "--out", str(tmp_path / "fig2")])
