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
