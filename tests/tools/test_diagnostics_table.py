from runs.archive import ArchivedRun, write_archive
from tools.diagnostics_table import main


def test_one_table_per_run_nearest_values_and_filters(tmp_path, capsys):
    path = tmp_path / "diag.json"
    metrics = {"diag_mixer_slope": {"steps": [1000, 11000, 21000], "values": [1e-10, 2.5e-6, 0.04]},
               "test_ep_length_mean": {"steps": [0, 20000], "values": [32.25, 7.3]}}
    run = {"name": "diomix", "env": "smax", "env_args": {"map_name": "2s3z"}}  # an archived config names its run
    write_archive(path, [ArchivedRun("a", {**run, "seed": 0, "option_trunk_grad": True}, metrics, "t"),
                         ArchivedRun("b", {**run, "seed": 2, "option_trunk_grad": False}, metrics, "t")])
    assert main([str(path), "--metrics", "diag_mixer_slope,test_ep_length_mean,nope", "--every", "10000",
                 "--keys", "seed,option_trunk_grad", "--where", "seed=0"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0] == "a (seed=0, option_trunk_grad=True)"
    assert out[2] == "| t_env | diag_mixer_slope | test_ep_length_mean | nope |"
    assert out[4:] == ["| 0 | 1e-10 | 32.2 | - |", "| 10000 | 2.5e-06 | 32.2 | - |", "| 20000 | 0.04 | 7.3 | - |"]
    assert main([str(path), "--metrics", "diag_mixer_slope", "--where", "seed=5"]) == 1
    assert "no run matches" in capsys.readouterr().err
    assert main([str(tmp_path / "missing.json"), "--metrics", "x"]) == 1
