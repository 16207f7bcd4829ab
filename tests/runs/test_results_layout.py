"""The layout of a results folder is spelled out once, in runs/layout.py, and every path comes from it."""
import ast
from pathlib import Path

from runs.layout import ResultsFolder

SRC = Path(__file__).resolve().parents[2] / "src"
FOLDER_NAMES = {"sacred", "models", "tb_logs", "option_traces", "sweep_logs", "claims"}


def test_each_part_of_a_run_and_a_sweep_has_its_documented_place():
    results = ResultsFolder("res")
    config = {"env": "sc2", "env_args": {"map_name": "3m"}, "name": "qmix"}
    assert results.sacred_dir(config) == Path("res/sacred/sc2_3m/qmix")
    assert results.models_dir("tok") == Path("res/models/tok")
    assert results.tb_dir("tok") == Path("res/tb_logs/tok")
    assert results.trace_file("tok", 400) == Path("res/option_traces/tok/400.csv")
    assert results.sweep_log("key") == Path("res/sweep_logs/key.log")
    assert results.claim_dir("key") == Path("res/sweep_logs/claims/key")


def test_the_sacred_records_are_found_where_sacred_writes_them(tmp_path):
    for run_dir in ("sc2_3m/qmix/2", "sc2_3m/qmix/1", "mpe_spread/vdn/1"):
        (tmp_path / "sacred" / run_dir).mkdir(parents=True)
        (tmp_path / "sacred" / run_dir / "run.json").write_text("{}")
    (tmp_path / "sacred" / "stray.json").write_text("{}")
    found = ResultsFolder(tmp_path).sacred_run_files()
    assert [p.parent.relative_to(tmp_path / "sacred").as_posix() for p in found] == [
        "mpe_spread/vdn/1", "sc2_3m/qmix/1", "sc2_3m/qmix/2"]


def spelled_folders(path: Path) -> list[str]:
    """The string constants of ``path``'s code that name a results folder (``"models"``,
    ``"tb_logs/x"``); prose (docstrings, help texts: they hold spaces) does not count."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and " " not in node.value:
            if node.value.split("/")[0] in FOLDER_NAMES:
                found.append(f"{path.relative_to(SRC)}:{node.lineno} {node.value!r}")
    return found


def test_no_module_but_the_layout_spells_a_results_folder():
    spelled = [hit for path in sorted(SRC.rglob("*.py")) if path != SRC / "runs" / "layout.py"
               for hit in spelled_folders(path)]
    assert not spelled, "ask runs/layout.py's ResultsFolder instead:\n  " + "\n  ".join(spelled)
