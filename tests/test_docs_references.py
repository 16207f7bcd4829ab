"""The docs and the code's comments name files and functions that exist, and never line numbers.

Checked texts: README.md and every docs/*.md (one test case each), and the comments and
docstrings of src/**/*.py and benchmarks/*.py (one case). ``reference_problems(text, base)``
returns the problems of one text; the rule it applies:

(a) Paths. A *path* is a run of the characters ``[A-Za-z0-9_.-/]`` (plus ``<>*{}$~``, so that
    placeholders are seen whole) that contains a ``/`` and ends in ``.py``, ``.yaml``, ``.md``,
    ``.json`` or ``.sh``, found anywhere in the text (prose, code spans, code blocks, comments;
    URLs ``scheme://...`` are removed first). The target of every Markdown link ``[..](target)``
    is a path too, whatever its extension (``scheme:`` and ``#anchor`` targets are not).
    Skipped, as outputs or placeholders rather than repository files: a path holding ``<``,
    ``>``, ``*``, ``{`` or ``}``, or a word in capitals in a component (``NAME.py``,
    ``ALG.yaml``, ``GRID_traces.json``; this skips ``README.md`` too), one starting with ``/``,
    ``~`` or ``$`` (absolute or environment paths), and one whose first component is ``results``
    (the run outputs). A path starting with ``../`` leaves the repository: a problem. Any other
    path must exist relative to the repository root or to ``src/``; a link target relative to
    the linking file's folder (as Markdown resolves it). A file name without ``/`` is not checked
    by (a).
(b) Names in files. Three forms name a function, class, method or module-level name:
    ``file.py:name`` anywhere (``name`` an identifier, possibly dotted:
    ``ldsa_agent.py:LDSAAgent.forward``); a code span of a ``.py`` file followed, after spaces
    and an optional ``(``, by a code span holding only a (dotted) identifier, optionally ending
    in ``()`` (```ldsa_agent.py` `LDSAAgent.forward` ``, single or double backticks); and a code
    span holding only a dotted name whose leading components are a module under ``src/``
    (```run.run_test` ``, ```modules.init.init_gru_` ``; not one ending in a file extension such
    as ```runs.csv` ``). Code spans are read outside fenced code blocks. The file resolves as in
    (a); a file name without ``/`` resolves to every repository file of that name (there must
    be one, and the name must be in one of them). The name must be defined in the file (parsed
    with ``ast``): ``A.b`` exactly (a class ``A`` with a method, class attribute or ``self.b``
    attribute ``b``), a single ``a`` as a module-level name (def, class, assignment, import) or
    as any class's member. A dotted name that is a module itself (```envs.smax.render` ``) passes.
(c) Line numbers. ``file.ext:NNN`` (the extensions of (a)) is a problem: name the file and
    the function instead, since line numbers drift with every edit.
(d) Excerpts. A line indented by 4 or more spaces whose code ends in a ``# file.py:name``
    comment quotes that code: beyond (b), the code (stripped) must appear verbatim in the
    source of that definition.
"""
from __future__ import annotations

import ast
import io
import os
import re
import tokenize
from functools import lru_cache
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"
EXTENSIONS = ("py", "yaml", "md", "json", "sh")
SKIPPED_DIRS = {".git", ".venv", "__pycache__", ".pytest_cache", "build", "dist"}  # and the top-level results/

_EXT = "|".join(EXTENSIONS)
URL = re.compile(r"[a-z]+://[^\s)\]>`'\"]+")
PATH = re.compile(r"(?<![\w./~$<>*{}-])([\w.~$<>*{}-]*(?:/[\w.<>*{}-]+)+\.(?:" + _EXT + r"))(?![\w/-])")
LINK = re.compile(r"\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
LINE_REF = re.compile(r"(?<![\w./-])([\w./-]+\.(?:" + _EXT + r")):(\d+)\b")
COLON_REF = re.compile(r"(?<![\w./-])([\w./-]+\.py):([A-Za-z_]\w*(?:\.[A-Za-z_]\w*)*)")
SPAN = re.compile(r"(`+)((?:(?!\n[ \t]*\n).)+?)\1", re.S)  # a code span: within one paragraph
DOTTED = r"[A-Za-z_]\w*(?:\.[A-Za-z_]\w*)*"
FILE_THEN_NAME = re.compile(r"(?<!`)(`{1,2})([\w./-]+\.py)\1\s*\(?\s*(`{1,2})(" + DOTTED + r")(?:\(\))?\3(?!`)")
EXCERPT = re.compile(r"^[ \t]{4,}(\S.*?)\s+#\s*([\w./-]+\.py):(" + DOTTED + r")\s*$", re.M)
MODULE_NAME = re.compile(r"[A-Za-z_]\w*(?:\.[A-Za-z_]\w*)+(?:\(\))?")
FILE_NAME = re.compile(r"\.(?:" + _EXT + r"|csv|txt|png|pt|log|npz|html|toml|ini|cfg)$")  # `runs.csv` names a file


@lru_cache(maxsize=None)
def repository_files() -> tuple[Path, ...]:
    """Every file of the checkout outside SKIPPED_DIRS, ``*.egg-info`` and the run outputs (results/)."""
    found = []
    for folder, dirs, files in os.walk(ROOT):
        dirs[:] = [d for d in dirs if d not in SKIPPED_DIRS and not d.endswith(".egg-info")
                   and not (Path(folder) == ROOT and d == "results")]
        found.extend(Path(folder) / name for name in files)
    return tuple(sorted(found))


def files_named(name: str) -> tuple[Path, ...]:
    return tuple(path for path in repository_files() if path.name == name)


def is_placeholder_or_output(path: str) -> bool:
    """Rule (a)'s skips: placeholders, absolute or environment paths, run outputs."""
    if any(char in path for char in "<>*{}") or path[0] in "/~$":
        return True
    parts = [part for part in path.split("/") if part not in ("", ".")]
    if parts and parts[0] == "results":
        return True
    return any(re.search(r"(?:^|[_.-])[A-Z][A-Z0-9]+(?:[_.-]|$)", part) for part in parts)


def resolve(path: str, base: Path | None = None) -> list[Path]:
    """The repository files ``path`` names: under ``base`` (a link's folder) if given, else under
    the root or src/; a bare file name: every repository file of that name."""
    if "/" not in path:
        return list(files_named(path))
    bases = [base] if base is not None else [ROOT, SRC]
    return [(folder / path) for folder in bases if (folder / path).exists()]


def path_problem(path: str, base: Path | None = None) -> str | None:
    if path.startswith("../") and (base is None or not (base / path).resolve().is_relative_to(ROOT)):
        return f"`{path}` points outside the repository"
    if is_placeholder_or_output(path):
        return None
    if not resolve(path, base):
        where = f"{base.relative_to(ROOT)}/" if base is not None and base != ROOT else "the root or src/"
        return f"`{path}` does not exist (relative to {where})"
    return None


@lru_cache(maxsize=None)
def defined_names(path: Path) -> tuple[frozenset[str], frozenset[str]]:
    """(qualified names, every member name) of a Python file: module-level defs, classes,
    assignments and imports as ``a``, class members (methods, class attributes, ``self.x``) as
    ``A.x`` (nested classes ``A.B.x``)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    qualified: set[str] = set()
    members: set[str] = set()

    def targets(node: ast.AST) -> list[str]:
        if isinstance(node, (ast.Assign, ast.AnnAssign, ast.AugAssign)):
            nodes = node.targets if isinstance(node, ast.Assign) else [node.target]
            return [n.id for t in nodes for n in ast.walk(t) if isinstance(n, ast.Name)]
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            return [(alias.asname or alias.name).split(".")[0] for alias in node.names]
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            return [node.name]
        return []

    def visit_class(cls: ast.ClassDef, prefix: str) -> None:
        for node in cls.body:
            for name in targets(node):
                qualified.add(f"{prefix}.{name}")
                members.add(name)
            if isinstance(node, ast.ClassDef):
                visit_class(node, f"{prefix}.{node.name}")
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                for sub in ast.walk(node):
                    if (isinstance(sub, ast.Attribute) and isinstance(sub.ctx, ast.Store)
                            and isinstance(sub.value, ast.Name) and sub.value.id == "self"):
                        qualified.add(f"{prefix}.{sub.attr}")
                        members.add(sub.attr)

    def visit_body(body: list[ast.stmt]) -> None:
        for node in body:
            qualified.update(targets(node))
            if isinstance(node, ast.ClassDef):
                visit_class(node, node.name)
            if isinstance(node, (ast.If, ast.Try)):  # names defined under `if`/`try` at module level
                visit_body(node.body + getattr(node, "orelse", []) + [s for h in getattr(node, "handlers", [])
                                                                      for s in h.body])

    visit_body(tree.body)
    return frozenset(qualified), frozenset(members)


def definition_sources(path: Path, name: str) -> list[str]:
    """The source text of every def or class of ``path`` that ``name`` names (as in ``defines``)."""
    source = path.read_text(encoding="utf-8")
    found = []

    def visit(body: list[ast.stmt], prefix: str) -> None:
        for node in body:
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                qualified = f"{prefix}{node.name}"
                if qualified == name or ("." not in name and node.name == name):
                    found.append(ast.get_source_segment(source, node) or "")
                if isinstance(node, ast.ClassDef):
                    visit(node.body, f"{qualified}.")

    visit(ast.parse(source).body, "")
    return found


def defines(path: Path, name: str) -> bool:
    qualified, members = defined_names(path)
    return name in qualified or ("." not in name and name in members)


def name_problem(file: str, name: str, text: str) -> str | None:
    """Rule (b) for ``name`` in ``file`` (as written in the doc); ``text`` quotes the reference."""
    if file.startswith("../") or is_placeholder_or_output(file):
        return None if not file.startswith("../") else f"{text}: `{file}` points outside the repository"
    candidates = [path for path in resolve(file) if path.suffix == ".py"]
    if not candidates:
        return f"{text}: no file `{file}` in the repository"
    if not any(defines(path, name) for path in candidates):
        shown = ", ".join(str(path.relative_to(ROOT)) for path in candidates)
        return f"{text}: `{name}` is not defined in {shown}"
    return None


def module_of(dotted: str) -> tuple[Path, str] | None:
    """For ``a.b.c``: the longest leading part that is a module under src/ (``src/a/b.py`` or
    ``src/a/b/__init__.py``) and the rest of the name ("" when all of it is a module); None if
    ``a`` is no src module."""
    parts = dotted.split(".")
    found = None
    for i in range(1, len(parts) + 1):
        stem = SRC.joinpath(*parts[:i])
        for candidate in (stem.with_suffix(".py"), stem / "__init__.py"):
            if candidate.is_file():
                found = (candidate, ".".join(parts[i:]))
    return found


def strip_code_blocks(text: str) -> str:
    """``text`` without fenced code blocks (their backticks are literal, not code spans)."""
    return re.sub(r"^(```|~~~).*?^\1[^\n]*$", "", text, flags=re.S | re.M)


def reference_problems(text: str, link_base: Path | None = None) -> list[str]:
    """The problems of rules (a)-(c) in ``text``; Markdown links resolve under ``link_base``
    (the linking file's folder; None: no links are read, as in Python comments)."""
    problems: list[str] = []
    links = [] if link_base is None else LINK.findall(text)
    plain = URL.sub(" ", text if link_base is None else LINK.sub("]", text))

    for number in LINE_REF.finditer(plain):
        problems.append(f"line-number reference `{number.group(0)}`: name the file and its function instead")

    for path in sorted(set(PATH.findall(plain))):
        problem = path_problem(path)
        if problem:
            problems.append(problem)
    for target in links:
        target = target.split("#")[0]
        if not target or re.match(r"[a-z]+:", target):
            continue
        problem = path_problem(target, link_base)
        if problem:
            problems.append(f"link {problem}")

    names: set[tuple[str, str, str]] = set()
    for ref in COLON_REF.finditer(plain):
        names.add((ref.group(1), ref.group(2), f"`{ref.group(0)}`"))
    spans_text = strip_code_blocks(plain)
    for ref in FILE_THEN_NAME.finditer(spans_text):
        names.add((ref.group(2), ref.group(4), f"`{ref.group(2)}` `{ref.group(4)}`"))
    for span in SPAN.finditer(spans_text):
        content = span.group(2).strip()
        if MODULE_NAME.fullmatch(content) and not FILE_NAME.search(content):
            dotted = content.removesuffix("()")
            found = module_of(dotted)
            if found and found[1] and not defines(found[0], found[1]):
                problems.append(f"`{content}`: `{found[1]}` is not defined in {found[0].relative_to(ROOT)}")
    for file, name, quoted in sorted(names):
        problem = name_problem(file, name, quoted)
        if problem:
            problems.append(problem)
    for excerpt in EXCERPT.finditer(plain):
        code, file, name = excerpt.group(1).strip(), excerpt.group(2), excerpt.group(3)
        sources = [src for path in resolve(file) if path.suffix == ".py" for src in definition_sources(path, name)]
        if sources and not any(code in src for src in sources):
            problems.append(f"excerpt `{code}` is not in {file}:{name}")
    return problems


def comments_and_docstrings(source: str) -> str:
    """The comments and docstrings of a Python source, one after the other."""
    pieces = [token.string for token in tokenize.generate_tokens(io.StringIO(source).readline)
              if token.type == tokenize.COMMENT]
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            docstring = ast.get_docstring(node, clean=False)
            if docstring:
                pieces.append(docstring)
    return "\n".join(pieces)


# --- the rule on made-up text: each kind of broken reference is found -----------------------

def test_rule_finds_a_missing_path():
    assert reference_problems("see `src/learners/no_such_learner.py`") == [
        "`src/learners/no_such_learner.py` does not exist (relative to the root or src/)"]
    assert reference_problems("checked by controllers/compatibility.py.") != []
    assert reference_problems("read `../shared/specs/DESIGN.md`") == [
        "`../shared/specs/DESIGN.md` points outside the repository"]


def test_rule_accepts_existing_paths_and_skips_outputs():
    text = ("`src/learners/q_learner.py`, learners/q_learner.py, `config/algs/ldsa.yaml`, "
            "`tests/test_docs_references.py`, `docs/ldsa.md`, `modules/gru.py`; outputs: "
            "`results/sacred/x/config.json`, `config/envs/<name>.yaml`, `config/algs/*.yaml`, "
            "`src/modules/mixers/NAME.py`, `/tmp/fig/summary.md`, `$HOME/x/y.json`; "
            "https://github.com/o/r/blob/main/no/such/file.py")
    assert reference_problems(text) == []


def test_rule_resolves_links_from_the_linking_folder():
    docs = ROOT / "docs"
    assert reference_problems("[ldsa](ldsa.md) [arch](architecture.md#seams) [web](https://x.org/a.md)", docs) == []
    assert reference_problems("[gone](no_such_page.md)", docs) == [
        "link `no_such_page.md` does not exist (relative to docs/)"]
    assert reference_problems("[out](../../elsewhere/spec.md)", docs) == [
        "link `../../elsewhere/spec.md` points outside the repository"]


def test_rule_finds_a_missing_function():
    good = ("`ldsa_agent.py` `LDSAAgent.forward`, ``ldsa_agent.py`` ``LDSAAgent.forward``, "
            "`learners/q_learner.py:QLearner.extra_terms`, "
            "`ldsa_learner.py:subtask_diversity`, `src/learners/ldsa_learner.py` (`LDSALearner`), "
            "`modules.init.init_gru_`, `learners.q_learner.with_total()`")
    assert reference_problems(good) == []
    assert reference_problems("`ldsa_agent.py` `LDSAAgent.no_such_method`") == [
        "`ldsa_agent.py` `LDSAAgent.no_such_method`: `LDSAAgent.no_such_method` is not defined in "
        "src/modules/agents/ldsa_agent.py"]
    assert reference_problems("``ldsa_agent.py`` ``LDSAAgent.no_such_method``") != []
    assert reference_problems("ldsa_learner.py:compute_td_loss") == [
        "`ldsa_learner.py:compute_td_loss`: `compute_td_loss` is not defined in src/learners/ldsa_learner.py"]
    assert reference_problems("`learners.q_learner.no_such_function`") == [
        "`learners.q_learner.no_such_function`: `no_such_function` is not defined in src/learners/q_learner.py"]
    assert reference_problems("`no_such_module.py:f`") == [
        "`no_such_module.py:f`: no file `no_such_module.py` in the repository"]


def test_rule_catches_breakage_in_a_real_doc():
    """docs/ldsa.md passes; a copy with one wrong path, one wrong method and one line number gives
    exactly those three problems."""
    text = (ROOT / "docs" / "ldsa.md").read_text(encoding="utf-8")
    assert reference_problems(text, ROOT / "docs") == []
    broken = text
    for good, bad in (("`tests/modules/test_ldsa_agent.py`", "`tests/modules/test_ldsa_agents.py`"),
                      ("`LDSAAgent.subtask_heads`", "`LDSAAgent.subtask_head`"),
                      ("`ldsa_controller.py`\n`LDSAMAC.select_actions`", "`ldsa_controller.py:41`")):
        assert good in broken, f"docs/ldsa.md changed: pick another reference to break than {good!r}"
        broken = broken.replace(good, bad, 1)
    assert sorted(reference_problems(broken, ROOT / "docs")) == sorted([
        "`tests/modules/test_ldsa_agents.py` does not exist (relative to the root or src/)",
        "`ldsa_agent.py` `LDSAAgent.subtask_head`: `LDSAAgent.subtask_head` is not defined in "
        "src/modules/agents/ldsa_agent.py",
        "line-number reference `ldsa_controller.py:41`: name the file and its function instead"])


def test_rule_checks_excerpts_against_the_named_definition():
    code = "    diff = phi.unsqueeze(1) - phi.detach().unsqueeze(0)   # ldsa_learner.py:"
    assert reference_problems(code + "subtask_diversity") == []
    assert reference_problems(code + "selection_stability") == [  # the right code under the wrong name
        "excerpt `diff = phi.unsqueeze(1) - phi.detach().unsqueeze(0)` is not in ldsa_learner.py:selection_stability"]
    assert reference_problems("    loss = td_loss - diversity   # ldsa_learner.py:subtask_diversity") == [
        "excerpt `loss = td_loss - diversity` is not in ldsa_learner.py:subtask_diversity"]


def test_rule_finds_line_numbers():
    assert reference_problems("(`ldsa_agent.py:117`)") == [
        "line-number reference `ldsa_agent.py:117`: name the file and its function instead"]
    assert reference_problems("config/algs/ldsa.yaml:3") != []


def test_rule_reads_only_comments_and_docstrings_of_python():
    source = ('"""Doc: see docs/no_such_doc.md."""\n'
              'x = "docs/also_missing.md"  # and learners/missing.py\n'
              'def f():\n    """f, as in ldsa_agent.py:12."""\n')
    found = reference_problems(comments_and_docstrings(source))
    assert len(found) == 3 and "also_missing" not in " ".join(found)


# --- the repository's docs and comments -------------------------------------------------------

DOCS = [ROOT / "README.md"] + sorted((ROOT / "docs").glob("*.md"))


@pytest.mark.parametrize("doc", DOCS, ids=[str(doc.relative_to(ROOT)) for doc in DOCS])
def test_doc_references(doc: Path):
    problems = reference_problems(doc.read_text(encoding="utf-8"), doc.parent)
    assert not problems, f"{doc.relative_to(ROOT)}:\n  " + "\n  ".join(problems)


def test_code_comment_and_docstring_references():
    problems = []
    for path in sorted(SRC.rglob("*.py")) + sorted((ROOT / "benchmarks").glob("*.py")):
        if "__pycache__" in path.parts:
            continue
        for problem in reference_problems(comments_and_docstrings(path.read_text(encoding="utf-8"))):
            problems.append(f"{path.relative_to(ROOT)}: {problem}")
    assert not problems, "\n  ".join([""] + problems)
