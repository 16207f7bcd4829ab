import json

import matplotlib.pyplot as plt
import pytest

from tools.plot_options import load_action_names, main, plot_action_counts, read_trace

TRACE = """episode,t,agent,option,action,reward
0,0,0,0,1,0
0,0,1,2,3,0
0,1,0,0,1,0.5
0,1,1,1,0,0.5
1,0,0,3,2,0
1,0,1,3,2,0
"""


@pytest.fixture
def trace(tmp_path):
    path = tmp_path / "traces" / "150.csv"
    path.parent.mkdir()
    path.write_text(TRACE)
    return path


def test_figures_are_written_as_png(trace, tmp_path, capsys):
    (trace.parent / "action_names.json").write_text(json.dumps(["N", "E", "S", "W"]))
    assert main([str(trace), "--episode", "0", "--out", str(tmp_path / "fig")]) == 0
    for name in ("150_ep0_option_timeline.png", "150_ep0_action_counts.png"):
        png = (tmp_path / "fig" / name).read_bytes()
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 1000
    assert "option_timeline" in capsys.readouterr().out


def test_missing_episode_is_an_error(trace, capsys):
    assert main([str(trace), "--episode", "7"]) == 2
    assert "no episode 7" in capsys.readouterr().err


def test_action_names_fallbacks(trace):
    rows = read_trace(trace)
    assert rows[3] == {"episode": 0, "t": 1, "agent": 1, "option": 1, "action": 0, "reward": 0.5}
    assert load_action_names(trace, rows, None) == ["a0", "a1", "a2", "a3"]
    assert load_action_names(trace, rows, "x,y") == ["x", "y"]


def test_action_counts_figure_counts_per_agent_and_option(trace, tmp_path, monkeypatch):
    rows = [row for row in read_trace(trace) if row["episode"] == 0]
    captured = {}
    original = plt.Figure.savefig

    def keep(fig, *args, **kwargs):
        captured["heights"] = [[round(p.get_height()) for p in ax.patches] for ax in fig.axes]
        return original(fig, *args, **kwargs)

    monkeypatch.setattr(plt.Figure, "savefig", keep)
    plot_action_counts(rows, 4, ["N", "E", "S", "W"], tmp_path / "c.png")
    # bars ordered option-major: agent 0 took action 1 twice under option 0
    agent0, agent1 = captured["heights"]
    assert agent0[0 * 4 + 1] == 2 and sum(agent0) == 2
    assert agent1[2 * 4 + 3] == 1 and agent1[1 * 4 + 0] == 1 and sum(agent1) == 2


TOKEN = "diomix_smax_3m_seed0_0123456789ab"


@pytest.fixture
def archive(trace, tmp_path):
    """A trace archive of ``trace`` (t_env 150) and of a second trace at t_env 40, made by archive_traces."""
    from tools.archive_traces import main as archive_main
    results = tmp_path / "results"
    folder = results / "option_traces" / TOKEN
    folder.mkdir(parents=True)
    (folder / "150.csv").write_text(trace.read_text())
    (folder / "40.csv").write_text(TRACE.replace("0,0,1,2,3,0", "0,0,1,0,0,0"))
    (folder / "action_names.json").write_text(json.dumps(["N", "E", "S", "W"]))
    path = tmp_path / "traces.json"
    assert archive_main(["--results", str(results), "--archive", str(path), "--steps", "all"]) == 0
    return path


def test_an_archived_trace_draws_the_same_figures_as_its_csv(trace, archive, tmp_path, capsys):
    (trace.parent / "action_names.json").write_text(json.dumps(["N", "E", "S", "W"]))
    assert main([str(trace), "--out", str(tmp_path / "from_csv")]) == 0
    # no --t-env: the run's largest archived, 150 (not 40, not the last in file order)
    assert main(["--archive", str(archive), "--run", TOKEN, "--out", str(tmp_path / "from_archive")]) == 0
    names = ["150_ep0_option_timeline.png", "150_ep0_action_counts.png"]
    assert sorted(p.name for p in (tmp_path / "from_archive").iterdir()) == sorted(names)
    for name in names:
        png = (tmp_path / "from_archive" / name).read_bytes()
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and png == (tmp_path / "from_csv" / name).read_bytes()
    assert str(tmp_path / "from_archive" / names[0]) in capsys.readouterr().out


def test_an_archived_trace_is_drawn_with_its_archived_action_names(archive, tmp_path, monkeypatch):
    import tools.plot_options as plot_options
    drawn = {}
    monkeypatch.setattr(plot_options, "plot_action_counts",
                        lambda rows, n_options, names, path: drawn.update(rows=rows, names=names) or path)
    assert main(["--archive", str(archive), "--run", TOKEN, "--t-env", "40", "--episode", "0",
                 "--out", str(tmp_path / "fig")]) == 0
    assert drawn["names"] == ["N", "E", "S", "W"]
    assert drawn["rows"][1] == {"episode": 0, "t": 0, "agent": 1, "option": 0, "action": 0, "reward": 0.0}
    assert (tmp_path / "fig" / "40_ep0_option_timeline.png").is_file()


@pytest.mark.parametrize(("args", "message"), [
    (["--run", "nope"], f"holds no run nope (it holds: {TOKEN} (t_env 40, 150))"),
    (["--run", TOKEN, "--t-env", "99"], f"holds run {TOKEN} at t_env 40, 150, not 99"),
])
def test_an_unknown_run_or_t_env_is_an_error_listing_the_archive(archive, tmp_path, capsys, args, message):
    assert main(["--archive", str(archive), *args, "--out", str(tmp_path / "fig")]) == 1
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert not (tmp_path / "fig").exists()


def test_unreadable_inputs_are_errors_not_tracebacks(trace, tmp_path, capsys):
    assert main(["--archive", str(tmp_path / "none.json"), "--run", TOKEN, "--out", str(tmp_path)]) == 1
    assert "no such archive" in capsys.readouterr().err
    broken = tmp_path / "broken.json"
    broken.write_text('{"format": "diomix option trace archive", "version": 1, "traces": [1]}')
    assert main(["--archive", str(broken), "--run", TOKEN, "--out", str(tmp_path)]) == 1
    assert "traces[0] is not an object" in capsys.readouterr().err
    (trace.parent / "action_names.json").write_text('["N", "E"]')
    assert main([str(trace)]) == 1
    assert f"2 action names, but {trace} takes action 3" in capsys.readouterr().err
    trace.write_text(TRACE.replace("1,0,1,3,2,0", "1,0,1,3"))
    assert main([str(trace)]) == 1
    assert f"{trace}, line 7: 4 cells, expected 6" in capsys.readouterr().err


@pytest.mark.parametrize("args", [[], ["x.csv", "--archive", "a.json", "--run", TOKEN, "--out", "o"],
                                  ["--archive", "a.json", "--out", "o"], ["--archive", "a.json", "--run", TOKEN],
                                  ["x.csv", "--t-env", "5"]])
def test_one_input_is_required(args):
    with pytest.raises(SystemExit) as exit_:
        main(args)
    assert exit_.value.code == 2
