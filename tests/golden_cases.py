"""The golden cases: what ``tests/golden/`` pins and how it is made.

``scripts/regenerate_golden.py`` writes the files from these functions and
``tests/test_golden.py`` recomputes them and compares. Two cases:

- **FMU alone** (``fmu_sequence.csv``): a scripted input sequence (setpoint and
  gain steps, FC switch-off and switch-on, FC and battery saturation with load
  shedding, a surplus nobody can absorb, the battery held at x_max), every
  output after each 1-s communication step.
- **Closed loop** (``closed_loop_<window>_<gains>_steps.csv``, ``..._plant.csv``
  and ``..._metrics.json``): 3 h of the default configuration, adaptive and
  fixed, in two windows: ``night`` (the study's start: FC and battery alone) and
  ``day`` (2012-05-16 09:00, broken clouds: PV, curtailment, an FC start, time
  outside the band); the MPC decisions and predicted trajectories per step, the
  plant series every 60 s, and the run's metrics (all but the solve times).

``provenance.json`` records the versions of the numerical stack and the FMU
source digest, so a failure says whether the code or a dependency moved.
"""

from __future__ import annotations

import importlib.metadata
import json
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

GOLDEN = Path(__file__).resolve().parent / "golden"
HOURS = 3.0
GAINS = ("adaptive", "fixed")
CASES = tuple((w, g) for w in ("night", "day") for g in GAINS)

# the scripted FMU sequence: (time from which it holds, inputs changed then)
START = dict(u_F=1.0, u_B=0.2, u_PV=1.0, chi_F=0.5, chi_B=0.5, w_PV=0.8, w_L=2.0,
             delta_F=True)
SEQUENCE = (
    (60.0, dict(u_F=1.5, u_B=-0.3, chi_F=3.141, chi_B=0.314)),   # setpoints and gains
    (120.0, dict(delta_F=False)),                                 # FC off: battery alone
    (180.0, dict(delta_F=True)),                                  # FC on again
    (240.0, dict(w_L=3.5, w_PV=0.0)),                             # both saturate: shedding
    (300.0, dict(w_L=0.1, w_PV=4.0, u_PV=4.0, u_F=0.2, u_B=-1.0)),  # surplus: curtailment
    (360.0, dict(w_L=0.5, w_PV=1.5, u_PV=1.5)),                   # battery fills up
)
FMU_END = 900.0
FMU_PARAMETERS = {"x_0_B": 2.98}


def versions() -> dict:
    out = {}
    for pkg in ("numpy", "scipy", "pandas", "casadi", "pyscipopt", "fmpy", "statsmodels"):
        try:
            out[pkg] = importlib.metadata.version(pkg)
        except importlib.metadata.PackageNotFoundError:
            out[pkg] = None
    try:
        from pyscipopt import Model

        out["scip"] = str(Model().version())
    except Exception:  # noqa: BLE001 (provenance only)
        out["scip"] = None
    return out


def provenance() -> dict:
    from plant.build import source_digest

    return {"packages": versions(), "fmu_source_sha256": source_digest(),
            "hours": HOURS, "fmu_end_s": FMU_END}


def fmu_sequence(fmu_path: Path | None = None) -> pd.DataFrame:
    """Every output of the FMU after each 1-s step of the scripted sequence."""
    from plant import FMUPlant

    with FMUPlant(fmu_path, parameters=FMU_PARAMETERS, inputs=START) as p:
        reals = tuple(n for n in p.outputs if p.variables[n].type == "Real")
        flags = tuple(n for n in p.outputs if p.variables[n].type == "Boolean")
        return scripted(p, reals, flags)


def scripted(plant, reals: tuple[str, ...], flags: tuple[str, ...]) -> pd.DataFrame:
    """The Real outputs ``reals`` and the flags ``flags`` of any plant.protocol.Plant
    started in START, after each 1-s step of the scripted sequence."""
    rows, t = [], 0.0
    changes = list(SEQUENCE)
    while t < FMU_END:
        if changes and t >= changes[0][0]:
            plant.set(**changes.pop(0)[1])
        plant.step_to(t + 1.0)
        t = plant.time
        rows.append([t, *plant.get_vector(reals), *plant.get_flags(flags)])
    return pd.DataFrame(rows, columns=["t", *reals, *flags])


# closed loop: what is compared, and how closely (see tests/test_golden.py)
STEP_EXACT = ("k", "delta_F", "delta_prev_F", "path", "tie_break")
STEP_CLOSE = ("x_measured_B", "u_F", "u_B", "objective", "pred_p_F_high", "pred_p_B_high",
              "pred_p_PV_high", "pred_x_B_high", "pred_p_F_low", "pred_p_B_low",
              "pred_p_PV_low", "pred_x_B_low")
PLANT_CLOSE = ("t", "k", "w_PV", "w_L", "p_F", "p_B", "p_PV", "x_B", "E_F", "E_B", "E_PV", "E_L",
               "E_shed", "E_curt")


WINDOWS = {"night": "2012-05-15 00:00", "day": "2012-05-16 09:00"}


def config(window: str):
    """The default configuration for HOURS from the window's start."""
    from cosim.config import ExperimentConfig

    cfg = ExperimentConfig().to_dict()
    cfg["run"]["hours"] = HOURS
    cfg["data"]["start"] = WINDOWS[window]
    return ExperimentConfig.from_dict(cfg)
# metrics that measure this machine, not the run
TIMING_KEYS = ("solve_time_mean_s", "solve_time_median_s", "solve_time_max_s")


def closed_loop(base: Path) -> dict[tuple[str, str], tuple[pd.DataFrame, pd.DataFrame, Path]]:
    """(steps, plant every 60 s, run folder) per (window, gains), run into ``base``."""
    from cosim.studies.closed_loop import run

    out = {}
    for w, g in CASES:
        folder = run(config(w), g, base / w / g)
        steps = folder.read_steps()
        plant = folder.read_plant(len(steps))
        keep = np.isclose(np.mod(plant["t"], 60.0), 0.0, atol=1e-9)
        out[w, g] = (steps[[*STEP_EXACT, *STEP_CLOSE]].reset_index(drop=True),
                  plant.loc[keep, list(PLANT_CLOSE)].reset_index(drop=True), folder.path)
    return out


def run_metrics(folder: Path, window: str) -> dict:
    """The metrics of a golden run, recomputed from its folder, without timings."""
    from cosim.analyses.metrics import compute_metrics
    from cosim.engine.folders import RunFolder

    metrics = compute_metrics(RunFolder(folder), config(window))
    return json.loads(json.dumps({k: v for k, v in metrics.items() if k not in TIMING_KEYS}))


def write_all(golden: Path = GOLDEN) -> list[Path]:
    golden.mkdir(parents=True, exist_ok=True)
    paths = [golden / "fmu_sequence.csv"]
    fmu_sequence().to_csv(paths[0], index=False, float_format="%.17g")
    with tempfile.TemporaryDirectory(prefix="droopmpc-golden-") as tmp:
        for (w, g), (steps, plant, folder) in closed_loop(Path(tmp)).items():
            for name, frame in (("steps", steps), ("plant", plant)):
                paths.append(golden / f"closed_loop_{w}_{g}_{name}.csv")
                frame.to_csv(paths[-1], index=False, float_format="%.17g")
            paths.append(golden / f"closed_loop_{w}_{g}_metrics.json")
            paths[-1].write_text(json.dumps(run_metrics(folder, w), indent=1, sort_keys=True)
                                 + "\n")
    paths.append(golden / "provenance.json")
    paths[-1].write_text(json.dumps(provenance(), indent=1) + "\n")
    return paths
