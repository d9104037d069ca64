"""The import rules of DESIGN.md, checked on the source: cli → steps → library → contracts/config/errors."""

import ast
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


LIBRARY = [p for p in PACKAGE.rglob("*.py") if p.parent.name != "steps" and p.name not in ("cli.py", "__main__.py", "api.py")]


@pytest.mark.parametrize("path", LIBRARY, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_nothing_below_the_steps_imports_them(path):
    upward = {name for name in imports(path) if name == "auvplan.steps" or name.startswith("auvplan.steps.") or name == "auvplan.cli"}
    assert not upward, f"{path.relative_to(PACKAGE)} imports {sorted(upward)}"


@pytest.mark.parametrize("path", modules("ocean") + modules("da"), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_ocean_and_da_never_import_torch_env_or_agents(path):
    upward = imports(path, "torch") | {n for n in imports(path) if n.startswith(("auvplan.env", "auvplan.agents", "auvplan.planners"))}
    assert not upward, f"{path.relative_to(PACKAGE)} imports {sorted(upward)}"
