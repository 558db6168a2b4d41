"""The architecture written in pyproject.toml's import-linter contracts holds, and
the contracts really catch what they forbid: each import below, added to a copy
of the packages, is one of the circles or upward imports the layering removed,
and must break a contract. Beside them, a check the contracts cannot make: no
module imports another module's private (underscore) name."""

from __future__ import annotations

import ast
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from project import PACKAGES

REPO = Path(__file__).resolve().parent.parent
LINT = [sys.executable, "-c", "import sys; from importlinter.cli import lint_imports_command; "
        "sys.exit(lint_imports_command())"]


def lint(root: Path) -> subprocess.CompletedProcess:
    # the root first on the path, so the packages found are the copy's, not the
    # installed (editable) checkout's
    return subprocess.run([*LINT, "--no-cache"], cwd=root, capture_output=True, text=True,
                          env={"PYTHONPATH": str(root), "PATH": "/usr/bin:/bin"})


def test_the_contracts_hold():
    res = lint(REPO)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-2000:]
    assert "0 broken" in res.stdout


@pytest.fixture(scope="module")
def copy(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("arch")
    shutil.copy(REPO / "pyproject.toml", root)
    for pkg in PACKAGES:
        shutil.copytree(REPO / pkg, root / pkg, ignore=shutil.ignore_patterns("__pycache__"))
    return root


@pytest.mark.parametrize("module, line, contract", [
    # a figure module reaching up into the campaign's orchestration
    ("cosim/analyses/plots.py", "from ..studies.campaign import CampaignFolder", "Layers"),
    # the loop drawing its own figure again
    ("cosim/engine/loop.py", "from ..analyses.plots import plot_run", "Layers"),
    # a study taking the CLI's error tuple
    ("cosim/studies/study.py", "from ..cli import main", "Layers"),
    # the plant reading the MPC's parameters, and the MPC the plant's resources
    ("plant/generate.py", "from controller import MicrogridParameters", "Layers"),
    ("sitedata/data.py", "from plant.resources import FMU_SOURCE_DIR", "Layers"),
    # the microgrid's description reading the MPC's or the plant's parameters
    ("microgrid/topology.py", "from controller import MicrogridParameters", "Layers"),
    ("microgrid/units.py", "from plant.parameters import PlantDynamics", "Layers"),
    # the settings and Problem 1 importing each other
    ("controller/parameters.py", "from .problem import Problem1", "No import circles"),
    # the FMU build and its parameters importing each other (inside a function)
    ("plant/parameters.py", "def _f():\n    from .build import build_fmu", "No import circles"),
    # two analyses importing each other
    ("cosim/analyses/windows.py", "from .plots import save", "No import circles"),
])
def test_readding_a_removed_import_breaks_a_contract(copy, module, line, contract):
    path = copy / module
    original = path.read_text()
    try:
        path.write_text(original + "\n\n" + line + "\n")
        res = lint(copy)
        assert res.returncode != 0, res.stdout[-2000:]
        broken = [ln for ln in res.stdout.splitlines() if ln.rstrip().endswith("BROKEN")]
        assert any(ln.startswith(contract) for ln in broken), res.stdout[-3000:]
    finally:
        path.write_text(original)


def _module_name(path: Path) -> str:
    rel = path.relative_to(REPO).with_suffix("")
    parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
    return ".".join(parts)


def test_no_private_name_is_imported_across_modules():
    found = []
    for pkg in PACKAGES:
        for path in sorted((REPO / pkg).rglob("*.py")):
            tree = ast.parse(path.read_text(), str(path))
            for node in ast.walk(tree):
                if not isinstance(node, ast.ImportFrom):
                    continue
                source = node.module or ""
                if node.level:  # relative: resolve against this module's package
                    here = _module_name(path).split(".")
                    base = here[:len(here) - node.level + (path.name == "__init__.py")]
                    source = ".".join([*base, *([node.module] if node.module else [])])
                if source.split(".")[0] not in PACKAGES:
                    continue
                found += [f"{path.relative_to(REPO)}:{node.lineno} imports {a.name} from "
                          f"{source}" for a in node.names
                          if a.name.startswith("_") and not a.name.startswith("__")]
    assert not found, "\n".join(found)
