"""The layers import only downward: core < envs < baselines < agents < experiments, hdl (peers that never import
each other). Every import counts, function-level ones included; only the package root (``armbench/__init__.py``,
env registration) and the command line (``armbench/cli.py``) sit above all layers."""

from __future__ import annotations

import ast
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: layer of each subpackage; equal ranks are peers (they may not import each other)
RANK = {"core": 0, "envs": 1, "baselines": 2, "agents": 3, "experiments": 4, "hdl": 4}
#: modules above every layer
ENTRY_POINTS = ("armbench", "armbench.cli")


def _package_dirs() -> dict[str, Path]:
    table = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    return {mod: ROOT / folder for mod, folder in table["tool"]["setuptools"]["package-dir"].items()}


def module_name(path: Path, dirs: dict[str, Path]) -> str | None:
    """The dotted module name of a source file (the longest package-dir that holds it)."""
    best = max((m for m, d in dirs.items() if path.is_relative_to(d)), key=lambda m: len(dirs[m].parts),
               default=None)
    if best is None:
        return None
    parts = [p for p in path.relative_to(dirs[best]).with_suffix("").parts if p != "__init__"]
    return ".".join([best, *parts])


def layer_of(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if parts[0] == "armbench" and len(parts) > 1 and parts[1] in RANK else None


def upward_imports(source: str, module: str) -> list[tuple[int, str]]:
    """(line, imported module) of every import in ``source`` (the text of ``module``) that points up or sideways."""
    me = layer_of(module)
    if module in ENTRY_POINTS or me is None:
        return []
    out = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # relative: resolve against this module's package
                pkg = module.split(".")[: -node.level]
                base = ".".join([*pkg, base] if base else pkg)
            names = [base] + [f"{base}.{a.name}" for a in node.names] if base == "armbench" else [base]
        else:
            continue
        for name in names:
            other = layer_of(name)
            if other is not None and other != me and RANK[other] >= RANK[me]:
                out.append((node.lineno, name))
    return out


def _sources() -> list[tuple[Path, str]]:
    dirs = _package_dirs()
    out = []
    for folder in set(dirs.values()):
        for path in folder.rglob("*.py"):
            if ".venv" in path.parts:
                continue
            mod = module_name(path, dirs)
            if mod is not None:
                out.append((path, mod))
    return sorted(set(out))


def test_no_upward_import():
    bad = [f"{path.relative_to(ROOT)}:{line} ({layer_of(mod)}) imports {name}"
           for path, mod in _sources() for line, name in upward_imports(path.read_text(encoding="utf-8"), mod)]
    assert not bad, "imports must point down the layers core < envs < baselines < agents < experiments, hdl:\n" \
        + "\n".join(bad)


def test_every_layer_is_a_package_dir():
    assert set(RANK) <= {m.split(".")[1] for m in _package_dirs() if m.count(".") == 1}


@pytest.mark.parametrize("source, module, expected", [
    ("def f():\n    from armbench.experiments import metrics\n", "armbench.agents.evaluation", 1),
    ("import armbench.agents.training\n", "armbench.baselines.x", 1),
    ("from armbench import agents\n", "armbench.envs.y", 1),
    ("from armbench.hdl import export\n", "armbench.experiments.study.cells", 1),  # peers
    ("from ..agents import training\n", "armbench.baselines.tuning", 1),
    ("from armbench.core.files import to_plain\nfrom armbench.envs import x\n", "armbench.baselines.z", 0),
    ("from armbench.agents import train\n", "armbench.cli", 0),
])
def test_the_check_catches_upward_imports(source, module, expected):
    """The checker itself: function-level, absolute, relative and peer imports are caught; downward ones are not."""
    assert len(upward_imports(source, module)) == expected
