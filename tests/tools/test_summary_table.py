"""The Markdown summary table: cells, column formats, missing metrics."""
from tools.summary_table import band, column_decimals, markdown_table


def row(alg, env, map_name, seeds, **stats):
    """A summary row with ``{metric}: (median, p25, p75)`` or ``{metric}: None`` (not logged)."""
    out = {"alg": alg, "env": env, "map": map_name, "seeds": seeds}
    for metric, values in stats.items():
        for stat, value in zip(("median", "p25", "p75"), values or ("", "", "")):
            out[f"{metric}_{stat}"] = value
    return out


def test_a_column_format_follows_its_largest_median():
    assert column_decimals([14.31, 6.2]) == 1
    assert column_decimals([-59.9]) == 1
    assert column_decimals([0.54, 0.0]) == 2
    assert column_decimals([0.003, 0.0004]) == 3
    assert column_decimals([0.0, 0.0]) == 2


def test_a_band_is_median_then_p25_to_p75():
    assert band(0.52, 0.42, 0.53, 2) == "0.52 [0.42, 0.53]"
    assert band(-50.04, -52.5, -47.25, 1) == "-50.0 [-52.5, -47.2]"
    assert band(0.001, 0.0, 0.004, 2) == "0.00"  # no band where p25 and p75 print alike


def test_table_rows_by_task_columns_and_a_metric_no_row_logged():
    rows = [
        row("diomix", "smax", "2s3z", 3, test_return=(14.32, 13.05, 14.41), test_won=(0.52, 0.42, 0.531), switch=None),
        row("qmix", "mpe_spread", "", 2, test_return=(-35.0, -37.5, -32.5), test_won=None, switch=None),
        row("vdn", "smax", "2s3z", 3, test_return=(10.9, 9.8, 11.3), test_won=(0.0, 0.0, 0.0), switch=None),
    ]
    assert markdown_table(rows, [], ["test_return", "test_won", "switch"]) == (
        "| task | alg | seeds | test_return | test_won |\n"
        "|---|---|---|---|---|\n"
        "| 2s3z | diomix | 3 | 14.3 [13.1, 14.4] | 0.52 [0.42, 0.53] |\n"
        "| 2s3z | vdn | 3 | 10.9 [9.8, 11.3] | 0.00 |\n"
        "| mpe_spread | qmix | 2 | -35.0 [-37.5, -32.5] | - |\n"
    )


def test_variant_keys_get_a_column_each():
    rows = [row("diomix", "smax", "3m", 2, test_return=(7.0, 6.0, 8.0)) | {"beta_lambda": "0.01"}]
    table = markdown_table(rows, ["beta_lambda"], ["test_return"])
    assert table.splitlines()[0] == "| task | alg | beta_lambda | seeds | test_return |"
    assert table.splitlines()[2] == "| 3m | diomix | 0.01 | 2 | 7.0 [6.0, 8.0] |"
