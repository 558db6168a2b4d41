"""The FMU against the Python reference plant on the golden scripted sequence.

    python scripts/compare_reference_plant.py [--ramp 30] [--loop HOURS --out DIR]

Prints, per group of signals, the largest |FMU - reference| over the 900 1-s
steps of tests/golden_cases.py's sequence (setpoint and gain steps, an FC off
and on, shedding, curtailment, a full battery), the references ramped over
``--ramp`` seconds: with the FMU at its default tolerances and at rtol 1e-11.
The second column shrinking with the FMU's tolerance says the difference is
the FMU's integration error. With ``--loop``, also the default configuration's
adaptive MPC for that many hours on each plant (runs in DIR/fmu and
DIR/reference): whether the decisions agree, and the plant series' largest
difference. docs/plant.md shows the output.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from golden_cases import FMU_PARAMETERS, START, scripted  # noqa: E402

from microgrid import paper  # noqa: E402
from plant import FMUPlant, build_fmu  # noqa: E402
from plant.reference_plant import ReferencePlant  # noqa: E402

GROUPS = {
    "unit and PV powers, shed, curtailed (pu)": ("p_", "pm_"),
    "frequencies mu, mu_i (rad/s)": ("mu",),
    "states of charge and energies (pu h)": ("x_", "E_"),
    "ramped references (pu, rad/(s pu))": ("u_ref_", "chi_ref_"),
}
TIGHT = {"rtol": 1e-11, "atol": 1e-13}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ramp", type=float, default=30.0, help="T_ramp, s (default 30)")
    ap.add_argument("--loop", type=float, default=None,
                    help="also run the closed loop this many hours on each plant")
    ap.add_argument("--out", type=Path, default=None, help="a new folder for --loop's runs")
    args = ap.parse_args(argv)
    if not 0.0 <= args.ramp <= 1800.0:
        ap.error(f"--ramp = {args.ramp!r} must lie in [0, 1800] s")
    if args.loop is not None and not (0.5 <= args.loop <= 48.0 and args.out is not None):
        ap.error(f"--loop = {args.loop!r} must lie in [0.5, 48] h, with --out")
    if args.out is not None and args.out.exists():
        ap.error(f"--out {args.out} exists; give a new folder")
    params = {**FMU_PARAMETERS, "T_ramp": args.ramp}
    with ReferencePlant(paper(), parameters=params, inputs=START) as p:
        names = tuple(n for n in p.outputs if not n.startswith("lim") and n != "shedding"
                      and n != "theta_0")
        flags = tuple(n for n in p.outputs if n.startswith("lim") or n == "shedding")
        ref = scripted(p, names, flags)
    fmu = build_fmu()
    runs = {}
    for label, extra in (("FMU defaults", {}), ("FMU rtol 1e-11", TIGHT)):
        with FMUPlant(fmu, parameters={**params, **extra}, inputs=START) as p:
            runs[label] = scripted(p, names, flags)
    print(f"| signals (T_ramp {args.ramp:g} s) | " + " | ".join(runs) + " |")
    print("|---|" + "---:|" * len(runs))
    for group, prefixes in GROUPS.items():
        cols = [n for n in names if n.startswith(prefixes)]
        cells = [f"{np.abs(r[cols].to_numpy() - ref[cols].to_numpy()).max():.1e}"
                 for r in runs.values()]
        print(f"| {group} | " + " | ".join(cells) + " |")
    cells = [str(int((r[list(flags)].to_numpy() != ref[list(flags)].to_numpy()).sum()))
             for r in runs.values()]
    print("| limit and shedding flags that differ (samples) | " + " | ".join(cells) + " |")
    if args.loop is not None:
        loop(args.loop, args.out)
    return 0


def loop(hours: float, out: Path) -> None:
    from cosim.config import ExperimentConfig
    from cosim.engine.loop import run
    from plant.reference_plant import ReferenceFactory

    cfg = ExperimentConfig().with_hours(hours)
    folders = {"fmu": run(cfg, "adaptive", out / "fmu"),
               "reference": run(cfg, "adaptive", out / "reference",
                                plant=ReferenceFactory(cfg.topology, cfg.plant))}
    steps = {k: f.read_steps() for k, f in folders.items()}
    plant = {k: f.read_plant(len(steps[k])) for k, f in folders.items()}
    a, b = steps["fmu"], steps["reference"]
    same = (list(a.path) == list(b.path)) and (a.delta_F == b.delta_F).all()
    du = max(float(np.abs(a[c] - b[c]).max()) for c in ("u_F", "u_B", "chi_F", "chi_B"))
    print(f"\nclosed loop, {hours:g} h adaptive ({len(a)} steps): paths and FC bits "
          f"{'the same' if same else 'DIFFER'}; largest setpoint or gain difference {du:.1e}")
    pa, pb = plant["fmu"], plant["reference"]
    for c in ("p_F", "p_B", "mu", "x_B"):
        print(f"  {c}: largest difference {float(np.abs(pa[c] - pb[c]).max()):.1e}")


if __name__ == "__main__":
    raise SystemExit(main())
