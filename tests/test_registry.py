"""The controller registry: a controller is one module, in the package or in a user's.

The in-tree controllers are found by their modules' ``CONTROLLER``; a user's comes
through the ``droopmpc.controllers`` entry point of a package installed beside
droopmpc (``tests/plugin``: a deadband controller that droopmpc's code never
names), and runs in ``run``, ``campaign`` and ``validate`` as it is.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tomllib
from dataclasses import replace
from pathlib import Path

import pandas as pd
import pytest
from cli_inprocess import droopmpc, one_error_line

from controller.mpc import CONTROLLER as MINMAX
from controller.registry import (
    Configuration,
    Controller,
    ControllerType,
    Registry,
    RegistryError,
    Section,
    declared_in,
    registry,
)
from controller.rule import CONTROLLER as RULE
from controller.rule import RuleSettings
from cosim.config import ExperimentConfig, sections
from cosim.engine.loop import controller_of
from cosim.engine.schema import decided, paths
from microgrid import paper

PLUGIN = Path(__file__).parent / "plugin"
CLI = [sys.executable, "-m", "cosim.cli"]


def install_plugin(target: Path) -> Path:
    """What an installer leaves of tests/plugin in ``target``: the package and its
    dist-info with the entry points of its pyproject.toml (the layout
    importlib.metadata reads; pip would need the wheel package to build it here)."""
    project = tomllib.loads((PLUGIN / "pyproject.toml").read_text())["project"]
    shutil.copytree(PLUGIN / "droopmpc_deadband", target / "droopmpc_deadband")
    info = target / f"{project['name'].replace('-', '_')}-{project['version']}.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {project['name']}\n"
                                   f"Version: {project['version']}\n")
    lines = [f"[{group}]\n" + "".join(f"{k} = {v}\n" for k, v in eps.items())
             for group, eps in project["entry-points"].items()]
    (info / "entry_points.txt").write_text("\n".join(lines))
    return target


def test_the_packages_own_controllers_are_found_in_their_modules():
    r = registry()
    assert [t.name for t in r.types][:3] == ["minmax", "rule", "scenario"]
    assert list(r.configurations)[:7] == ["adaptive", "fixed", "adaptive_ce",
                                          "adaptive_prescient", "rule", "scenario",
                                          "scenario_fixed"]
    assert r.configuration("rule").controller == "rule"
    assert [t.origin for t in r.types][:3] == ["controller.mpc", "controller.rule",
                                               "controller.scenario"]
    # what the rest of droopmpc reads from it
    assert paths()[:7] == ("optimal", "time_limit", "work_limit", "soft", "shifted",
                           "heuristic", "rule")
    assert decided()[:2] == ("optimal", "rule")
    assert list(sections()) == ["run", "microgrid", "plant", "data", "forecast", "solver",
                                "rule", "scenario", "campaign"]
    for name in ("adaptive", "rule", "scenario"):
        assert isinstance(controller_of(ExperimentConfig(), name), Controller)


def test_a_module_with_a_controller_is_all_an_in_tree_controller_needs(tmp_path, monkeypatch):
    """declared_in scans a package: a new module with CONTROLLER is found, a module
    without one is not, and the order is the controllers' names."""
    pkg = tmp_path / "mine"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "helpers.py").write_text("X = 1\n")
    (pkg / "zeta.py").write_text(
        "from controller.rule import CONTROLLER as R\nfrom dataclasses import replace\n"
        "from controller.registry import Configuration\n"
        "CONTROLLER = replace(R, name='zeta', section=None, configurations=(Configuration("
        "'zeta', 'fixed', 'median', '#000000', 'z'),))\n")
    (pkg / "alpha.py").write_text(
        "from controller.rule import CONTROLLER as R\nfrom dataclasses import replace\n"
        "from controller.registry import Configuration\n"
        "CONTROLLER = replace(R, name='alpha', section=None, configurations=(Configuration("
        "'alpha', 'fixed', 'median', '#000000', 'a'),))\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    found = declared_in("mine")
    assert [t.name for t in found] == ["alpha", "zeta"]
    assert [t.origin for t in found] == ["mine.alpha", "mine.zeta"]
    r = Registry.of([MINMAX, *found])
    assert list(r.configurations)[-2:] == ["alpha", "zeta"]


def _bad(**change) -> ControllerType:
    return replace(RULE, origin="test", **change)


@pytest.mark.parametrize(("change", "says"), [
    (dict(name="Rule!"), "its name must be"),
    (dict(configurations=()), "declares no configuration"),
    (dict(decided=("optimal",)), "hold every decided path"),
    (dict(configurations=(Configuration("r2", "both", "median", "#000000", ""),)),
     "gains must be one of adaptive, fixed"),
    (dict(configurations=(Configuration("r2", "fixed", "oracle", "#000000", ""),)),
     "forecast must be one of"),
    (dict(configurations=(Configuration("r2", "fixed", "scenarios", "#000000", ""),)),
     "must say how many"),
    (dict(configurations=(Configuration("r2", "fixed", "median", "red", ""),)),
     "colour must be"),
    (dict(section=Section("rule", RuleSettings, {"soc_on": ("1", "[0, 1]", "")})),
     "gives no unit, range and meaning for soc_off"),
])
def test_a_declaration_droopmpc_could_not_use_is_refused_in_one_line(change, says):
    with pytest.raises(RegistryError, match=says) as exc:
        Registry.of([_bad(**change)])
    assert "\n" not in str(exc.value) and " (test): " in str(exc.value)


@pytest.mark.parametrize(("other", "what"), [
    (dict(name="rule2", section=None), "configuration 'rule'"),
    (dict(name="rule2", configurations=(Configuration("r2", "fixed", "median", "#000000",
                                                      ""),)), "section 'rule'"),
    (dict(section=None, configurations=(Configuration("r2", "fixed", "median", "#000000",
                                                      ""),)), "controller 'rule'"),
])
def test_no_name_is_declared_twice(other, what):
    with pytest.raises(RegistryError, match=f"declares the {what}"):
        Registry.of([RULE, _bad(**other)])


def test_an_unregistered_configuration_is_named_with_the_registered_ones():
    with pytest.raises(RegistryError, match="unknown configuration 'oracle'; registered: "
                                            "adaptive, fixed"):
        registry().configuration("oracle")
    assert "[scenario] K" in str(pytest.raises(
        ValueError, ExperimentConfig.from_dict,
        {"scenario": {"K": 101}, "forecast": {"n_scenarios": 100}}).value)


@pytest.fixture(scope="module")
def plugin_env(tmp_path_factory):
    """An environment in which the deadband package is installed (PYTHONPATH)."""
    target = install_plugin(tmp_path_factory.mktemp("site"))
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(target), *filter(None, [env.get("PYTHONPATH")])])
    return env


def cli(env, *args, timeout=300):
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=timeout,
                          env=env)


@pytest.mark.slow
def test_a_controller_from_another_package_runs_in_run_validate_and_campaign(
        tmp_path, plugin_env):
    env = plugin_env
    # droopmpc knows it: its configuration, its section and its keys' reference
    res = cli(env, "config")
    assert res.returncode == 0, res.stderr
    assert "[deadband]\nfc_on_above = 0.6\nsoc_floor = 0.25\n" in res.stdout
    assert "deadband" in cli(env, "run", "--help").stdout

    run = tmp_path / "run"
    res = cli(env, "run", "--configuration", "deadband", "--hours", "6", "--out", str(run),
              "--quiet")
    assert res.returncode == 0, res.stderr
    assert "not solved" not in res.stderr  # its own path counts as decided
    steps = pd.read_csv(run / "steps.csv")
    assert len(steps) == 12 and set(steps["path"]) == {"deadband"}
    # each step's FC bit is the deadband's rule on the bounds the step recorded
    net = (0.5 * (steps["w_L_low_0"] + steps["w_L_high_0"])
           - 0.5 * (steps["w_PV_low_0"] + steps["w_PV_high_0"]).clip(upper=4.0))
    B = paper().storage[0]
    share = (steps["x_measured_B"] - B.x_min) / (B.x_max - B.x_min)
    assert ((net > 0.6) | (share < 0.25)).astype(int).tolist() == steps["delta_F"].tolist()
    status = json.loads((run / "run.json").read_text())
    assert status["status"] == "complete" and status["gains"] == "deadband"
    assert (run / "metrics.json").exists() and (run / "fig3.png").exists()

    res = cli(env, "validate", str(run))
    assert res.returncode == 0, res.stderr
    assert (run / "validation.json").exists()

    cfg = tmp_path / "c.toml"
    cfg.write_text('[deadband]\nfc_on_above = 0.8\n\n[campaign]\nstart = "2012-05-16 06:00"\n'
                   'windows = 2\nwindow_hours = 3.0\nstride_hours = 30.0\n'
                   'configurations = ["deadband", "fixed"]\n')
    out = tmp_path / "campaign"
    res = cli(env, "campaign", "--out", str(out), "--config", str(cfg), "--workers", "1",
              "--quiet")
    assert res.returncode == 0, res.stderr
    win = pd.read_csv(out / "windows.csv")
    assert sorted(win["configuration"]) == ["deadband", "deadband", "fixed", "fixed"]
    assert (win["status"] == "complete").all()
    assert (win.loc[win["configuration"] == "deadband", "paths.deadband"] == 6).all()

    # a bad value of its own key is refused in one line before anything is written
    bad = tmp_path / "bad.toml"
    bad.write_text("[deadband]\nfc_on_above = 20.0\n")
    res = cli(env, "run", "--configuration", "deadband", "--config", str(bad), "--out",
              str(tmp_path / "never"))
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert res.stderr.strip().splitlines() == [
        "droopmpc: error: [deadband] fc_on_above = 20.0 must be in [0, 10] pu"]
    assert not (tmp_path / "never").exists()

    # without the package, its run is refused in one line, and changed in nothing
    def files():  # the lock file holds the pid of the last process that held it
        return {p: p.read_bytes() for p in run.rglob("*") if p.is_file() and p.name != ".lock"}

    before = files()
    res = droopmpc("run", "--out", str(run), "--resume", "--hours", "7")
    assert "[deadband]" in one_error_line(res)
    assert files() == before
