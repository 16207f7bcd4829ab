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
              ("epsilon_finish=1.5", "epsilon_finish", "[0, 1]")]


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
    assert build_config("diomix", "smax_3m", ["option_epsilon_start=-1"])["option_epsilon_start"] == -1.0
    with pytest.raises(ConfigError, match=r"'option_epsilon_start' = 2.0 is out of range: allowed \(-inf, 1\]"):
        build_config("diomix", "smax_3m", ["option_epsilon_start=2"])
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
