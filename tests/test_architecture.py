"""The import rules of docs/architecture.md, checked on the source: cli → steps → library → contracts/schema/errors."""

import ast
import re
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "auvplan"


def imports(path: Path, package: str = "auvplan") -> set[str]:
    """Every module of ``package`` that ``path`` imports, at the top or inside functions."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found |= {node.module} | {f"{node.module}.{alias.name}" for alias in node.names}
        elif isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
    return {name for name in found if name == package or name.startswith(f"{package}.")}


def modules(under: str) -> list[Path]:
    return sorted((PACKAGE / under).rglob("*.py")) if (PACKAGE / under).is_dir() else [PACKAGE / f"{under}.py"]


@pytest.mark.parametrize("path", modules("steps"), ids=lambda p: p.stem)
def test_no_step_imports_another_step(path):
    own = f"auvplan.steps.{path.stem}"
    others = {name for name in imports(path) if name.startswith("auvplan.steps.") and not name.startswith(own)}
    assert not others, f"{path.name} imports {sorted(others)}"


LIBRARY = [p for p in PACKAGE.rglob("*.py") if p.parent.name not in ("steps", "cli") and p.name not in ("__main__.py", "api.py")]


@pytest.mark.parametrize("path", LIBRARY, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_nothing_below_the_steps_imports_them(path):
    upward = {name for name in imports(path) if name.split(".")[:2] in (["auvplan", "steps"], ["auvplan", "cli"])}
    assert not upward, f"{path.relative_to(PACKAGE)} imports {sorted(upward)}"


@pytest.mark.parametrize("path", modules("ocean") + modules("da"), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_ocean_and_da_never_import_torch_env_or_agents(path):
    upward = imports(path, "torch") | {n for n in imports(path) if n.startswith(("auvplan.env", "auvplan.agents", "auvplan.planners"))}
    assert not upward, f"{path.relative_to(PACKAGE)} imports {sorted(upward)}"


@pytest.mark.parametrize("path", modules("env") + modules("agents"), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_env_and_agents_never_import_loaders_and_env_never_ocean(path):
    """The environment and the agents receive opened datasets: the steps (and the API) open and check the files."""
    below = {n for n in imports(path) if n.startswith("auvplan.loaders") or (path.parent.name == "env" and n.startswith("auvplan.ocean"))}
    assert not below, f"{path.relative_to(PACKAGE)} imports {sorted(below)}"


MAX_PARAMETERS = 8
# entry points whose keywords mirror a command's options, as the public API's do: each step's run()
ENTRY_POINTS = {f"steps/{p.name}:run" for p in modules("steps")}
# compiled numba kernels take their arrays and scalars one by one (nopython code takes no dataclass)
COMPILED = "numba"


def wide_functions() -> set[str]:
    """``module:function`` of every function outside cli/ and api.py with more than :data:`MAX_PARAMETERS` parameters
    (self and cls not counted), compiled kernels and the steps' entry points left out."""
    found = set()
    for path in PACKAGE.rglob("*.py"):
        where = str(path.relative_to(PACKAGE))
        if where.startswith("cli/") or where == "api.py":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if not isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                continue
            arguments = node.args.posonlyargs + node.args.args + node.args.kwonlyargs
            count = len([a for a in arguments if a.arg not in ("self", "cls")])
            compiled = any(COMPILED in ast.unparse(d) for d in node.decorator_list)
            if count > MAX_PARAMETERS and not compiled and f"{where}:{node.name}" not in ENTRY_POINTS:
                found.add(f"{where}:{node.name}")
    return found


def test_no_internal_function_takes_more_than_eight_parameters():
    """Group parameters that travel together in a small frozen dataclass (as steps.assimilate.Options, agents.runs.Inputs)."""
    wide = wide_functions()
    assert not wide, f"more than {MAX_PARAMETERS} parameters: {sorted(wide)}"


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {module_name(p): p for p in PACKAGE.rglob("*.py")}


def import_time_edges(path: Path) -> set[str]:
    """The modules of the package that ``path`` imports when it is imported: top-level statements (under ``if``
    and ``try`` too, ``TYPE_CHECKING`` blocks included), not imports inside functions; ``from pkg import sub``
    counts as an import of the submodule."""
    found = set()

    def visit(body):
        for node in body:
            if isinstance(node, ast.If | ast.Try):
                visit(node.body + node.orelse + [n for h in getattr(node, "handlers", []) for n in h.body])
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                found.update(f"{node.module}.{a.name}" if f"{node.module}.{a.name}" in MODULES else node.module for a in node.names)
            elif isinstance(node, ast.Import):
                found.update(a.name for a in node.names)

    visit(ast.parse(path.read_text()).body)
    return {name for name in found if name in MODULES}


def test_no_circle_of_imports():
    graph = {name: import_time_edges(path) - {name} for name, path in MODULES.items()}
    state, path, circles = {}, [], []

    def walk(node):
        state[node] = "open"
        path.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == "open":
                circles.append(" → ".join(path[path.index(nxt):] + [nxt]))
            elif nxt not in state:
                walk(nxt)
        path.pop()
        state[node] = "done"

    for name in sorted(graph):
        if name not in state:
            walk(name)
    assert not circles, circles


ROOT = PACKAGE.parent
SCRIPTS = sorted((ROOT / "benchmarks").glob("*.py")) + sorted((ROOT / "experiments").glob("*.py"))


@pytest.mark.parametrize("path", SCRIPTS, ids=lambda p: str(p.relative_to(ROOT)))
def test_benchmarks_and_experiments_say_what_they_measure_first(path):
    """A script's first line (its ``--help`` description) says what it measures, not which issue asked for it."""
    summary = (ast.get_docstring(ast.parse(path.read_text())) or "").split("\n")[0]
    assert summary, f"{path.name} has no module docstring"
    assert not re.search(r"\bissues? #?\d|#\d", summary, re.IGNORECASE), f"{path.name}: {summary!r}"


@pytest.mark.parametrize("path", SCRIPTS, ids=lambda p: str(p.relative_to(ROOT)))
def test_experiments_share_only_their_common_modules_and_benchmarks_import_none(path):
    """An experiment imports another only through experiments.common and experiments.oracle; a speed benchmark imports none."""
    shared = ("experiments.common", "experiments.oracle") if path.parent.name == "experiments" else ()
    used = {name for name in imports(path, "experiments") if not name.startswith(shared)}
    assert not used, f"{path.relative_to(ROOT)} imports {sorted(used)}"


def test_the_layer_diagram_names_every_module_and_package_of_the_top_level():
    text = (ROOT / "docs" / "architecture.md").read_text()
    diagram = text[text.index("## Layers"):].split("```")[1]
    top = [p.name + ("/" if p.is_dir() else "") for p in PACKAGE.iterdir() if (p.suffix == ".py" or (p / "__init__.py").exists())]
    missing = [name for name in top if name not in diagram and name not in ("__init__.py", "__main__.py")]
    assert not missing, f"docs/architecture.md's layers leave out {missing}"
