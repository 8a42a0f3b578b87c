"""The layout holds: no import circle, imports in the allowed directions, package faces that only
re-export, and one module that names the files of a run folder.

Static: every ``import`` and ``from ... import`` of every module of ``agents``, ``truckroll_env``,
``benchmarks`` and ``train.py`` is read from its source (imports inside functions included), so a
lazy import cannot hide a circle.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("agents", "truckroll_env", "benchmarks")
#: the only module that may name a file inside a run folder
RUN_FOLDER_MODULE = "agents.learning.run_folder"


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def sources() -> dict[str, Path]:
    """Every module of the project by its dotted name."""
    found = {module_name(p): p for package in PACKAGES for p in (ROOT / package).rglob("*.py")}
    found["train"] = ROOT / "train.py"
    return found


MODULES = sources()


def imported(name: str, path: Path) -> Iterator[str]:
    """The project's modules that ``name`` imports, wherever in the file the import stands."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # relative: from the package this module is in
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, *([base] if base else [])])
            # `from package import module` imports that module; `from module import name` it
            targets = [f"{base}.{alias.name}" if f"{base}.{alias.name}" in MODULES else base
                       for alias in node.names]  # fmt: skip
        else:
            continue
        for target in targets:
            while target and target not in MODULES:  # `import a.b.c`: the deepest module known
                target = target.rpartition(".")[0]
            if target and target != name:
                yield target


GRAPH = {name: set(imported(name, path)) for name, path in MODULES.items()}


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_the_graph_sees_lazy_and_relative_imports() -> None:
    # a lazy import inside a function, and `from package import module`
    assert "agents.bounds.clairvoyant" in GRAPH["agents.evaluation.evaluate"]
    assert "agents.evaluation.baselines.lqg" in GRAPH["agents.evaluation.baselines.__main__"]
    assert "truckroll_env.core" in GRAPH["truckroll_env.env"]  # truckroll_env imports relatively
    assert circles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_no_import_circle_anywhere() -> None:
    assert circles(GRAPH) == []


def reaching(prefix: str, forbidden: tuple[str, ...]) -> list[str]:
    """``module -> import`` pairs from the modules under ``prefix`` into ``forbidden``."""
    return sorted(f"{name} -> {target}" for name, targets in GRAPH.items()
                  if name == prefix or name.startswith(prefix + ".")
                  for target in targets
                  if any(target == f or target.startswith(f + ".") for f in forbidden))  # fmt: skip


def test_the_imports_run_in_the_allowed_directions() -> None:
    # controllers are the ground floor of agents: no bound, learning, evaluation or analysis
    assert reaching("agents.controllers", ("agents.bounds", "agents.learning",
                                           "agents.evaluation", "agents.analysis",
                                           "agents.residual")) == []  # fmt: skip
    # bounds stand on the controllers' interface alone: no learning, and no evaluation (which
    # runs them as baselines)
    assert reaching("agents.bounds", ("agents.learning", "agents.evaluation", "agents.analysis",
                                      "agents.residual")) == []  # fmt: skip
    # the physics and the envs stand alone; the command line of training is nobody's library
    assert reaching("truckroll_env", ("agents",)) == []
    assert [f"{n} -> train" for n, targets in GRAPH.items() if "train" in targets] == []


def test_package_faces_only_re_export() -> None:
    """An ``__init__.py`` of ``agents`` holds its docstring, imports and ``__all__``: no code.
    (``truckroll_env``'s registers the Gymnasium ids, which is what importing it is for.)"""
    offenders = []
    for name, path in MODULES.items():
        if path.name != "__init__.py" or not name.startswith("agents"):
            continue
        for k, node in enumerate(ast.parse(path.read_text()).body):
            docstring = k == 0 and isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant)
            face = isinstance(node, (ast.Import, ast.ImportFrom)) or (
                isinstance(node, ast.Assign)
                and [getattr(t, "id", None) for t in node.targets] == ["__all__"]
            )
            if not (docstring or face):
                offenders.append(f"{name}:{node.lineno}")
    assert offenders == []


#: what names a file inside a run folder: a string that holds one of these
RUN_FILE_TOKENS = ("config.yml", "args.yml", "best_model", ".zip", "_vecnormalize", "vecnormalize.",
                   "_replay_buffer", ".npz", ".pkl", "monitor.csv", "sweep_trial")  # fmt: skip
#: the run folder's sub-folders: named where a path is built (``run / "tb"``, ``tb_log_name=``)
RUN_FOLDER_NAMES = ("checkpoints", "tb", "evaluation")


def strings_in_code(source: str) -> Iterator[tuple[int, str]]:
    """Every string of a module that could name a run folder's file: its string constants but
    the docstrings, and the sub-folder names where they make a path."""
    tree = ast.parse(source)
    docstrings = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                docstrings.add(id(body[0].value))
    for node in ast.walk(tree):
        if (isinstance(node, ast.Constant) and isinstance(node.value, str)
                and id(node) not in docstrings
                and any(t in node.value for t in RUN_FILE_TOKENS)):  # fmt: skip
            yield node.lineno, node.value
        operands: list[ast.expr] = []
        if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Div):
            operands = [node.left, node.right]
        elif isinstance(node, ast.keyword) and node.arg in ("tb_log_name", "log_path"):
            operands = [node.value]
        for operand in operands:
            if isinstance(operand, ast.Constant) and operand.value in RUN_FOLDER_NAMES:
                yield operand.lineno, operand.value


def names_a_run_file(code: str) -> bool:
    """Whether the code ``code`` names a file or sub-folder of a run folder."""
    return any(True for _ in strings_in_code(code))


@pytest.mark.parametrize("code", ['run / "best_model.zip"', 'x = "checkpoints/step_1.zip"',
                                  'p = run / "checkpoints"', 'open(run / "config.yml")',
                                  'f"{model}_vecnormalize.npz"', 'learn(tb_log_name="tb")'])  # fmt: skip
def test_the_run_file_check_sees_each_name(code: str) -> None:
    assert names_a_run_file(code)


@pytest.mark.parametrize("code", ['"""A docstring about best_model.zip."""', 'desc = "evaluation"',
                                  'case = "step_70"', 'x = out / "summary.csv"'])  # fmt: skip
def test_the_run_file_check_passes_other_strings(code: str) -> None:
    assert not names_a_run_file(code)


def test_only_the_run_folder_module_names_its_files() -> None:
    """Training, resuming, evaluation, watch, the sweep and rl_zoo3's import all go through
    :class:`agents.learning.run_folder.RunFolder`: no other module spells a file of a run folder."""
    assert any(True for _ in strings_in_code(MODULES[RUN_FOLDER_MODULE].read_text()))
    offenders = [f"{name}:{line}: {text!r}" for name, path in sorted(MODULES.items())
                 if name.startswith("agents") and name != RUN_FOLDER_MODULE or name == "train"
                 for line, text in strings_in_code(path.read_text())]  # fmt: skip
    assert offenders == []
