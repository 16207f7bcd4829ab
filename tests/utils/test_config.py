import pytest

from utils.config import CONFIG_DIR, ConfigError, build_config, parse_overrides, validate


def test_merge_order_default_env_alg_overrides(tmp_path):
    (tmp_path / "envs").mkdir()
    (tmp_path / "algs").mkdir()
    (tmp_path / "default.yaml").write_text("lr: 0.1\ngamma: 0.9\nt_max: 10\nname: ''\nenv_args: {a: 1, b: 2}\n")
    (tmp_path / "envs" / "e.yaml").write_text("lr: 0.2\nt_max: 20\nenv_args: {b: 3}\n")
    (tmp_path / "algs" / "a.yaml").write_text("name: alg\nlr: 0.3\n")
    config = build_config("a", "e", ["t_max=30", "env_args.a=5"], config_dir=tmp_path)
    assert config == {"lr": 0.3, "gamma": 0.9, "t_max": 30, "name": "alg", "env_args": {"a": 5, "b": 3}}


def test_real_configs_merge():
    config = build_config("qmix", "mpe_spread", ["lr=0.005", "env_args.local_ratio=0.25"])
    assert config["lr"] == 0.005 and config["mixer"] == "qmix"
    assert config["rnn_hidden_dim"] == 64 and config["env_args"]["local_ratio"] == 0.25


def test_unknown_override_key_names_closest_key():
    with pytest.raises(ConfigError, match="unknown config key 'lerning_rate'") as err:
        build_config("qmix", "mpe_spread", ["lerning_rate=0.1"])
    with pytest.raises(ConfigError, match="did you mean 'lr'"):
        build_config("qmix", "mpe_spread", ["lrr=0.1"])
    assert "lerning_rate" in str(err.value)


def test_wrong_type_rejected():
    with pytest.raises(ConfigError, match="'t_max' expects int, got str 'many'"):
        build_config("qmix", "mpe_spread", ["t_max=many"])
    with pytest.raises(ConfigError, match="'double_q' expects bool"):
        build_config("qmix", "mpe_spread", ["double_q=1"])
    with pytest.raises(ConfigError, match="'t_max' expects int, got float 1.5"):
        build_config("qmix", "mpe_spread", ["t_max=1.5"])


def test_numbers_in_scientific_notation_are_accepted():
    config = build_config("qmix", "mpe_spread", ["lr=1e-4", "t_max=2e6"])
    assert config["lr"] == pytest.approx(1e-4) and config["t_max"] == 2_000_000 and isinstance(config["t_max"], int)


def test_missing_yaml_names_path_and_lists_existing():
    with pytest.raises(ConfigError) as err:
        build_config("qmx", "mpe_spread", [])
    message = str(err.value)
    assert "algs/qmx.yaml" in message and "qmix" in message and "vdn" in message


def test_unknown_key_in_a_yaml_names_the_file(tmp_path):
    (tmp_path / "envs").mkdir()
    (tmp_path / "algs").mkdir()
    (tmp_path / "default.yaml").write_text("lr: 0.1\nname: ''\n")
    (tmp_path / "envs" / "e.yaml").write_text("lr: 0.2\n")
    (tmp_path / "algs" / "a.yaml").write_text("lrate: 0.3\n")
    with pytest.raises(ConfigError, match=r"algs/a.yaml: unknown config key 'lrate'; did you mean 'lr'"):
        build_config("a", "e", [], config_dir=tmp_path)


def test_parse_overrides_nested_and_typed():
    assert parse_overrides(["a.b.c=1", "a.b.d=x", "e=true", "f=[1, 2]"]) == {
        "a": {"b": {"c": 1, "d": "x"}}, "e": True, "f": [1, 2]}
    with pytest.raises(ConfigError, match="not of the form key=value"):
        parse_overrides(["novalue"])


def test_validate_int_for_float_and_null_rejected():
    assert validate({"lr": 1}, {"lr": 0.5}) == {"lr": 1.0}
    with pytest.raises(ConfigError, match="must not be null"):
        validate({"lr": None}, {"lr": 0.5})


BAD_VALUES = [("train_every=0", "train_every", "[1, inf)"), ("t_max=0", "t_max", "[1, inf)"),
              ("t_max=-5", "t_max", "[1, inf)"), ("gamma=2", "gamma", "[0, 1]"),
              ("grad_norm_clip=-1", "grad_norm_clip", "(0, inf)"), ("batch_size=0", "batch_size", "[1, inf)"),
              ("batch_size_run=0", "batch_size_run", "[1, inf)"), ("test_nepisode=0", "test_nepisode", "[1, inf)"),
              ("target_update_interval=0", "target_update_interval", "[1, inf)"),
              ("n_options=0", "n_options", "[1, inf)"), ("rnn_hidden_dim=0", "rnn_hidden_dim", "[1, inf)"),
              ("torch_threads=0", "torch_threads", "[1, inf)"), ("lr=-1", "lr", "(0, inf)"),
              ("lr=.inf", "lr", "(0, inf) and finite"), ("lr=.nan", "lr", "(0, inf)"),
              ("env_args.max_cycles=-5", "env_args.max_cycles", "[1, inf)"), ("seed=-1", "seed", "[0, 4294967295]"),
              ("epsilon_finish=1.5", "epsilon_finish", "[0, 1]"), ("kappa=0", "kappa", "(0, inf)"),
              ("kappa=-0.1", "kappa", "(0, inf)"), ("kappa=.inf", "kappa", "(0, inf) and finite"),
              ("beta_lambda=-0.001", "beta_lambda", "[0, inf)"), ("beta_lambda=.nan", "beta_lambda", "[0, inf)"),
              ("beta_omega=-1", "beta_omega", "[0, inf)"),
              ("env_args.reward_scale=.nan", "env_args.reward_scale", "(0, inf) and finite"),
              ("env_args.reward_scale=.inf", "env_args.reward_scale", "(0, inf) and finite"),
              ("env_args.reward_scale=0", "env_args.reward_scale", "(0, inf) and finite"),
              ("env_args.reward_scale=-1", "env_args.reward_scale", "(0, inf) and finite")]


@pytest.mark.parametrize("override,key,allowed", BAD_VALUES)
def test_out_of_range_values_name_key_value_and_range(override, key, allowed):
    value = override.split("=", 1)[1]
    with pytest.raises(ConfigError) as err:
        build_config("qmix", "mpe_spread", [override])
    message = str(err.value)
    assert f"config key '{key}' = " in message and f"is out of range: allowed {allowed}" in message
    assert value.strip(".").lower() in message.lower()


def test_smax_max_steps_and_option_epsilon_ranges():
    with pytest.raises(ConfigError, match=r"'env_args.max_steps' = -5 is out of range: allowed \[1, inf\)"):
        build_config("diomix", "smax_3m", ["env_args.max_steps=-5"])
    assert build_config("diomix", "smax_3m", [])["option_epsilon_start"] is None  # null: the action epsilon's
    assert build_config("diomix", "smax_3m", ["option_epsilon_start=0.5"])["option_epsilon_start"] == 0.5
    assert build_config("diomix", "smax_3m", ["option_epsilon_start=0.5", "option_epsilon_start=null"])[
        "option_epsilon_start"] is None
    for value in ("2", "-1"):
        with pytest.raises(ConfigError, match=r"'option_epsilon_start' = .* is out of range: allowed \[0, 1\]"):
            build_config("diomix", "smax_3m", [f"option_epsilon_start={value}"])
    with pytest.raises(ConfigError, match="'option_epsilon_anneal_time' expects int"):
        build_config("diomix", "smax_3m", ["option_epsilon_anneal_time=abc"])
    with pytest.raises(ConfigError, match="'batch_size' = 64 exceeds buffer_size 32"):
        build_config("qmix", "mpe_spread", ["batch_size=64", "buffer_size=32"])


@pytest.mark.parametrize("args", [("qmix", "mpe_spread", ["name=exp/a"]), ("qmix", "mpe_spread", ["name=.."]),
                                  ("../default", "mpe_spread", []), ("qmix", "../envs/smax_3m", [])])
def test_names_that_would_split_a_run_across_folders_are_refused(args):
    with pytest.raises(ConfigError, match="must be a plain name, without '/' or '..'"):
        build_config(*args)


def test_every_shipped_config_is_in_range():
    for alg in sorted(p.stem for p in (CONFIG_DIR / "algs").glob("*.yaml")):
        for env in sorted(p.stem for p in (CONFIG_DIR / "envs").glob("*.yaml")):
            build_config(alg, env, [])


def write_configs(root, algs: dict, envs: dict):
    for folder, files in (("algs", algs), ("envs", envs)):
        (root / folder).mkdir(parents=True, exist_ok=True)
        for name, text in files.items():
            (root / folder / f"{name}.yaml").write_text(text)
    (root / "default.yaml").write_text((CONFIG_DIR / "default.yaml").read_text())
    return root


def test_a_file_builds_on_its_base_and_a_loop_is_named(tmp_path):
    root = write_configs(tmp_path, {"a": "name: a\nlr: 0.5\ngamma: 0.5\n", "b": "base: a\nname: b\nlr: 0.25\n",
                                    "c": "base: b\nname: c\n", "x": "base: y\n", "y": "base: x\n"},
                         {"e": "env: mpe_spread\nenv_args: {n_agents: 2}\n"})
    config = build_config("c", "e", [], config_dir=root)
    assert (config["name"], config["lr"], config["gamma"]) == ("c", 0.25, 0.5)
    assert "base" not in config
    with pytest.raises(ConfigError, match=r"'base' chain loops: x -> y -> x"):
        build_config("x", "e", [], config_dir=root)


def test_a_family_member_is_its_family_file_with_the_variant_key_set(tmp_path):
    root = write_configs(tmp_path, {"a": "name: a\n"},
                         {"fam": "variants: env_args.map_name\nenv: smax\nenv_args: {map_name: 3m}\nt_max: 7\n",
                          "fam_big": "base: fam\nenv_args: {map_name: 27m_vs_30m}\nbuffer_obs_dtype: uint8\n"})
    member = build_config("a", "fam_2s3z", [], config_dir=root)
    assert member["env_args"]["map_name"] == "2s3z" and member["t_max"] == 7 and "variants" not in member
    big = build_config("a", "fam_big", [], config_dir=root)
    assert big["env_args"]["map_name"] == "27m_vs_30m" and big["buffer_obs_dtype"] == "uint8"
    with pytest.raises(ConfigError, match=r"config file not found: .*nope.yaml\n  available in .*: fam, fam_big; "
                                          r"and fam_<env_args.map_name>"):
        build_config("a", "nope", [], config_dir=root)


def test_every_smax_map_has_its_env_config_and_an_unknown_map_names_the_valid_ones(capsys):
    from envs.smax.scenarios import SCENARIOS
    from main import main

    for map_name in SCENARIOS:
        assert build_config("qmix", f"smax_{map_name}", [])["env_args"]["map_name"] == map_name
    assert main(["--config=qmix", "--env-config=smax_3mm"]) == 2
    err = capsys.readouterr().err
    assert "3mm" in err and "2s3z" in err and "27m_vs_30m" in err


def test_evaluate_without_a_checkpoint_path_is_refused():
    with pytest.raises(ConfigError, match=r"config key 'evaluate' = True needs 'checkpoint_path' \(the networks to "
                                          r"evaluate\); without one it would evaluate untrained networks"):
        build_config("qmix", "mpe_spread", ["evaluate=True"])
    assert build_config("qmix", "mpe_spread", ["evaluate=True", "checkpoint_path=results/models/x"])["evaluate"]


def test_an_unknown_optimizer_is_refused_naming_the_key_and_every_valid_one_builds():
    from types import SimpleNamespace

    import torch

    from learners.utils import build_optimiser
    from utils.config import CHOICES

    with pytest.raises(ConfigError, match=r"config key 'optimizer': unknown value 'sgd' \(valid: adam, adamw, rmsprop\)"):
        build_config("qmix", "mpe_spread", ["optimizer=sgd"])
    args = SimpleNamespace(lr=1e-3, optim_eps=1e-5, weight_decay=0.0, optim_alpha=0.99)
    for name in CHOICES["optimizer"]:  # the list agrees with build_optimiser's
        assert build_config("qmix", "mpe_spread", [f"optimizer={name}"])["optimizer"] == name
        build_optimiser([torch.nn.Parameter(torch.zeros(1))], SimpleNamespace(**vars(args), optimizer=name))


def test_console_metrics_defaults_to_compact_and_a_bad_value_exits_2_naming_the_key_and_the_valid_ones(tmp_path, capsys):
    from main import main

    assert build_config("diomix", "smax_3m", [])["console_metrics"] == "compact"
    assert build_config("diomix", "smax_3m", ["console_metrics=all"])["console_metrics"] == "all"
    results = tmp_path / "results"
    assert main(["--config=qmix", "--env-config=mpe_spread", "with", "console_metrics=verbose",
                 f"local_results_path={results}"]) == 2
    assert "config key 'console_metrics': unknown value 'verbose' (valid: compact, all)" in capsys.readouterr().err
    assert not results.exists()


def test_a_resume_may_change_console_metrics_also_from_a_checkpoint_made_before_it():
    from utils.config import merge_resume_config

    config = build_config("qmix", "mpe_spread", ["console_metrics=all", "t_max=2000"])
    saved = {key: value for key, value in build_config("qmix", "mpe_spread", []).items() if key != "console_metrics"}
    assert merge_resume_config(config, saved, 1000)["console_metrics"] == "all"
    with pytest.raises(ConfigError, match="'lr'"):
        merge_resume_config({**config, "lr": 0.5}, saved, 1000)


@pytest.mark.parametrize("value", ["", "' '"])
def test_an_empty_local_results_path_is_refused_naming_the_key(value):
    with pytest.raises(ConfigError, match=r"config key 'local_results_path' is empty: it would write into the "
                                          r"current directory"):
        build_config("qmix", "mpe_spread", [f"local_results_path={value}"])
