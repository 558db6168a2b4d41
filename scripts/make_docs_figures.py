"""Make the documentation's figures and result tables from result folders.

Every figure in ``docs/figures/`` and every table in ``docs/generated/`` comes
from here, so a change that moves a result shows in the diff of these files.
Each table file starts with where its numbers came from: the command, the
commit the runs recorded (their ``provenance.json``), the date and the machine.

    python scripts/make_docs_figures.py                      # runs what it needs
    python scripts/make_docs_figures.py --year FOLDER ...    # reuses finished folders

Without a folder for a result, the script runs its command into
``build/docs-results/<result>/`` (reused when it is complete there). The year
takes about half an hour on 2 cores per pair of configurations; the other
results take minutes. ``--only`` limits the results made.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import platform
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from cosim.config import ExperimentConfig
from cosim.engine.policy import code_changed
from cosim.studies.zoom import for_manual
from microgrid.roles import UP_TIME

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
FIGURES = DOCS / "figures"
GENERATED = DOCS / "generated"
CACHE = ROOT / "build" / "docs-results"
MADE_BY = "made_by.json"  # what this script records of a result it made itself

# result -> (the droopmpc command that makes it, figures to copy: source -> name)
RESULTS = {
    "study": (["study"], {"study.png": "study.png", "adaptive/fig3.png": "fig3_adaptive.png",
                          "validation_error.png": "validation_error.png",
                          "validation_zoom.png": "validation_zoom.png"}),
    "four_units": (["study", "--config", "examples/four_units.toml"],
                   {"study.png": "four_units_study.png",
                    "adaptive/fig3.png": "four_units_fig3_adaptive.png"}),
    "diesel": (["study", "--config", "examples/diesel.toml"],
               {"study.png": "diesel_study.png",
                "adaptive/fig3.png": "diesel_fig3_adaptive.png"}),
    "sensitivity": (["sensitivity"], {"sensitivity_tau.png": "sensitivity_tau.png",
                                      "sensitivity_X.png": "sensitivity_X.png"}),
    "ramps": (["ramps"], {"ramps.png": "ramps.png", "ramps_update.png": "ramps_update.png"}),
    "links": (["link-study", "--bench", "examples/bench/paper.toml"], {"links.png": "links.png"}),
    "year": (["campaign"], {"campaign.png": "campaign.png"}),
    "second_site": (["study", "--config", "examples/greensboro.toml"],
                    {"study.png": "second_site_study.png",
                     "adaptive/fig3.png": "second_site_fig3_adaptive.png"}),
    "second_site_campaign": (["campaign", "--config", "examples/greensboro.toml"],
                             {"campaign.png": "second_site_campaign.png"}),
    "controllers": (["campaign", "--config", "examples/controllers.toml"],
                    {"campaign.png": "controllers_campaign.png",
                     "reliability.png": "controllers_reliability.png"}),
}
# the study's updates replayed through both plants (droopmpc zoom STUDY): name ->
# the command's options, the figures to copy (source -> name); made from the study
ZOOMS = {"zoom": ([], {"zoom_adaptive.png": "zoom_adaptive.png"}),
         "zoom_stepped": (["--T-ramp", "0"],
                          {"zoom_adaptive_clean.png": "zoom_stepped_adaptive.png"})}
# figures drawn from the data alone (no run): name -> the command's arguments
DRAWN = {"forecast_day": [],
         "second_site_week": ["data", "--config", "examples/greensboro.toml", "--figure"]}
# results whose figures and tables include `droopmpc validate FOLDER`'s
TABLES_OF_VALIDATE = ("study", "four_units", "diesel", "second_site")
# result -> tables its folder writes, copied into docs/generated/<result>_<name>
TABLES = {"study": ("table.md", "validation.md"), "four_units": ("table.md", "validation.md"),
          "diesel": ("table.md", "validation.md"),
          "ramps": ("ramps.md",), "links": ("links.md",), "year": ("summary.md",),
          "second_site": ("table.md", "validation.md"), "second_site_campaign": ("summary.md",),
          "controllers": ("summary.md",)}
# the marker a result's folder writes when it is complete (by its command)
MARKERS = {"study": "study.json", "campaign": "campaign.json"}


def this_machine() -> str:
    return f"{os.cpu_count()} cores, {platform.system()} {platform.machine()}"


def complete(folder: Path, result: str) -> bool:
    if not all((folder / src).is_file() for src in RESULTS[result][1]):
        return False
    marker = MARKERS.get(RESULTS[result][0][0])
    if marker is None:  # the sweeps write their figures last
        return True
    try:
        return json.loads((folder / marker).read_text())["status"] == "complete"
    except (OSError, ValueError, KeyError):
        return False


def run(result: str, folder: Path) -> None:
    """Make the result in the cache: resumed where its command can resume, else anew."""
    cmd = [sys.executable, "-m", "cosim.cli", *RESULTS[result][0], "--out", str(folder)]
    if folder.exists():
        if RESULTS[result][0][0] in MARKERS:
            cmd.append("--resume")
        else:
            shutil.rmtree(folder)  # an unfinished sweep in our own cache
    for c in (cmd, [*cmd[:3], "validate", str(folder)]) if result in TABLES_OF_VALIDATE else (cmd,):
        c = [*c, "--quiet"] if c[3] in ("study", "campaign") else c
        print("$", " ".join(c[2:]), flush=True)
        subprocess.run(c, cwd=ROOT, check=True)
    record_made(folder)


def record_made(folder: Path) -> None:
    """Leave MADE_BY in a folder this script made: the commit, whether the code
    differed from it, the date."""
    made = dict(commit=git("rev-parse", "--short=7", "HEAD") or "unknown",
                dirty=code_changed(ROOT),
                date=dt.datetime.now(dt.UTC).strftime("%Y-%m-%d"))
    (folder / MADE_BY).write_text(json.dumps(made) + "\n")


def made_at(p: dict) -> str:
    """``commit C[ with local changes], DATE`` of a :func:`provenance` record."""
    return f"commit {p['commit']}{' with local changes' if p['dirty'] else ''}, {p['date']}"


def gains_table(run: Path) -> str:
    """How an adaptive run used its gains, per unit, from its steps.csv: the steps the
    unit was connected, how many of them at chi_min and at chi_max, and its mean
    share of the difference between the two cases' powers, D_i / D (docs/controller.md),
    over the steps with a spread D > 1e-6 pu."""
    cfg = ExperimentConfig.from_toml(run / "config.toml")
    mg, steps = cfg.microgrid, pd.read_csv(run / "steps.csv")
    names = [u.name for u in cfg.topology.units]
    on = {n: (steps[f"delta_{n}"] > 0.5).to_numpy() if f"delta_{n}" in steps
          else np.ones(len(steps), bool) for n in names}
    d = {n: np.where(on[n], steps[f"pred_p_{n}_low"] - steps[f"pred_p_{n}_high"], 0.0)
         for n in names}
    total = sum(d.values())
    spread = total > 1e-6
    rows = ["| unit | steps connected | at chi_min | at chi_max | mean share of the case "
            "difference |", "|---|---|---|---|---|"]
    for n in names:
        chi = steps[f"chi_{n}"].to_numpy()
        c = on[n]
        share = (d[n][c & spread] / total[c & spread]).mean() if (c & spread).any() else 0.0
        rows.append(f"| {n} | {c.sum()} of {len(steps)} | "
                    f"{np.isclose(chi[c], mg.chi_min, rtol=1e-6).sum()} | "
                    f"{np.isclose(chi[c], mg.chi_max, rtol=1e-6).sum()} | {share:.1%} |")
    return "\n".join(rows) + "\n"


def runs_table(folder: Path) -> str:
    """The runs of every unit with a minimum up time, per configuration of a study,
    from each run's steps.csv and metrics.json: starts, hours on, the runs as their
    lengths in hours, the shortest one that ended, and the stops the plant flagged
    as before the up time."""
    rows = ["| configuration | unit | up time (h) | starts | hours on | runs (h) | "
            "shortest ended run (h) | early stops (plant) |", "|---|---|---|---|---|---|---|---|"]
    for run in sorted(p for p in folder.iterdir() if (p / "metrics.json").is_file()):
        cfg = ExperimentConfig.from_toml(run / "config.toml")
        steps = pd.read_csv(run / "steps.csv")
        units = json.loads((run / "metrics.json").read_text())["units"]
        for u in cfg.topology.having(UP_TIME):
            bits = steps[f"delta_{u.name}"].astype(int).tolist()
            lengths, n = [], 0
            for b in [*bits, 0]:
                if b:
                    n += 1
                elif n:
                    lengths.append(n * cfg.microgrid.dT)
                    n = 0
            m = units[u.name]
            shortest = "-" if m["shortest_run_h"] is None else f"{m['shortest_run_h']:g}"
            rows.append(f"| {run.name} | {u.name} | {u.up_time:g} | {m['starts']} | "
                        f"{m['on_hours']:g} | {', '.join(f'{x:g}' for x in lengths)} | "
                        f"{shortest} | {m['short_runs']} |")
    return "\n".join(rows) + "\n"


def year_facts(folder: Path) -> str:
    """What the year page says in words, computed from the campaign's windows.csv:
    in how many windows adaptive beats fixed, the gain relative to fixed in the
    darkest and brightest third of the windows, how much of the gap to perfect
    foresight adaptive gains close, and where the softened problem was needed."""
    w = pd.read_csv(folder / "windows.csv")
    w = w[w["status"] == "complete"]
    by = {c: g.set_index("window_start") for c, g in w.groupby("configuration")}
    a, f = by["adaptive"], by["fixed"]
    rows = ["| | |", "|---|---|"]
    wins = int(((a["pv_energy_puh"] > f["pv_energy_puh"])
                & (a["fc_energy_puh"] < f["fc_energy_puh"])).sum())
    rows.append(f"| windows where adaptive has more PV and less FC than fixed | {wins} of "
                f"{len(a)} |")
    third = len(f) // 3
    order = f["pv_available_puh"].sort_values().index
    for name, idx in (("darkest", order[:third]), ("brightest", order[-third:])):
        gain = (a.loc[idx, "pv_energy_puh"].sum() / f.loc[idx, "pv_energy_puh"].sum() - 1)
        rows.append(f"| PV of adaptive against fixed, {name} third of the windows | "
                    f"{gain:+.1%} |")
    if "adaptive_prescient" in by:
        p = by["adaptive_prescient"]
        closed = ((a["pv_energy_puh"].sum() - f["pv_energy_puh"].sum())
                  / (p["pv_energy_puh"].sum() - f["pv_energy_puh"].sum()))
        rows.append(f"| share of the PV gap between fixed gains and perfect foresight that "
                    f"adaptive gains close | {closed:.0%} |")
    for c in ("adaptive", "fixed"):
        g = by[c]
        months = pd.to_datetime(g.index).month
        winter = g["fallback_steps"][(months >= 11) | (months <= 3)].sum()
        total = g["fallback_steps"].sum()
        rows.append(f"| {c}: steps not solved to optimality, and the share in windows "
                    f"starting November to March | {int(total)}, {winter / max(total, 1):.1%} |")
    return "\n".join(rows) + "\n"


def git(*args: str) -> str:
    return subprocess.run(["git", *args], capture_output=True, text=True,
                          cwd=ROOT).stdout.strip()


def provenance(folder: Path) -> dict:
    """Commit and date of the runs in a result folder, as they recorded them: every
    run writes provenance.json. The sweeps' cases write none; for them the record
    this script leaves when it makes the folder (MADE_BY) is used."""
    records = sorted(folder.rglob("provenance.json"))
    if records:
        revisions, dirty = set(), False
        for r in records:
            p = json.loads(r.read_text())
            revisions.add((p.get("git_revision") or "unknown")[:7])
            dirty |= bool(p.get("git_dirty"))
        newest = max(p.stat().st_mtime for p in folder.rglob("*") if p.is_file())
        date = dt.datetime.fromtimestamp(newest, dt.UTC).strftime("%Y-%m-%d")
        return dict(commit=", ".join(sorted(revisions)), dirty=dirty, date=date)
    try:
        return json.loads((folder / MADE_BY).read_text())
    except (OSError, ValueError):
        raise SystemExit(f"make_docs_figures: error: {folder} records no commit (no "
                         f"provenance.json, no {MADE_BY}); let this script make it") from None


def header(result: str, folder: Path, machine: str, table: str = "") -> str:
    p = provenance(folder)
    cmd = "droopmpc " + " ".join(RESULTS[result][0]) + " --out FOLDER"
    if table == "validation.md":
        cmd = f"{cmd}` then `droopmpc validate FOLDER"
    return (f"<!-- made by scripts/make_docs_figures.py; do not edit -->\n"
            f"*Made by `{cmd}` at {made_at(p)}, on {machine}.*\n\n")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    for r in RESULTS:
        ap.add_argument(f"--{r.replace('_', '-')}", type=Path, metavar="FOLDER",
                        help=f"a finished {r} folder to take the {r} from")
    ap.add_argument("--only", nargs="+", choices=[*RESULTS, *ZOOMS, *DRAWN],
                    default=[*RESULTS, *ZOOMS, *DRAWN])
    ap.add_argument("--machine", default=this_machine(),
                    help="the machine that made the folders (default: this one, "
                         f"'{this_machine()}')")
    args = ap.parse_args(argv)
    FIGURES.mkdir(parents=True, exist_ok=True)
    GENERATED.mkdir(parents=True, exist_ok=True)
    # every result is made before anything is copied: the copies change the checkout,
    # and the runs made after them would record it as changed
    folders = {}
    needed = [r for r in RESULTS if r in args.only or (r == "study" and any(
        z in args.only for z in ZOOMS))]
    for result in needed:
        folder = getattr(args, result)
        if folder is None:
            folder = CACHE / result
            if not complete(folder, result):
                run(result, folder)
        if not complete(folder, result):
            print(f"make_docs_figures: error: {folder} holds no complete {result}",
                  file=sys.stderr)
            return 2
        folders[result] = folder
    zooms = {}
    for name in (z for z in ZOOMS if z in args.only):
        zooms[name] = folder = CACHE / name
        if not (folder / "zoom.md").is_file():
            shutil.rmtree(folder, ignore_errors=True)  # an unfinished zoom in our cache
            cmd = [sys.executable, "-m", "cosim.cli", "zoom", str(folders["study"]),
                   "--out", str(folder), *ZOOMS[name][0]]
            print("$", " ".join(cmd[2:]), flush=True)
            subprocess.run(cmd, cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
            record_made(folder)
    for name, folder in zooms.items():
        for src, fig in ZOOMS[name][1].items():
            shutil.copyfile(folder / src, FIGURES / fig)
        cmd = " ".join(["droopmpc zoom STUDY --out FOLDER", *ZOOMS[name][0]])
        (GENERATED / f"{name}.md").write_text(
            "<!-- made by scripts/make_docs_figures.py; do not edit -->\n"
            f"*Made by `droopmpc study --out STUDY` at {made_at(provenance(folders['study']))}"
            f", then `{cmd}` at {made_at(provenance(folder))}, on {args.machine}.*\n\n"
            + for_manual((folder / "zoom.md").read_text()))
        print(f"{name}: from {folder}")
    for result, folder in folders.items():
        if result not in args.only:
            continue
        for src, name in RESULTS[result][1].items():
            shutil.copyfile(folder / src, FIGURES / name)
        head = header(result, folder, args.machine)
        for table in TABLES.get(result, ()):
            text = re.sub(r"^(#+) ", r"\1## ", (folder / table).read_text(), flags=re.M)
            (GENERATED / f"{result}_{table}").write_text(
                header(result, folder, args.machine, table) + text)
        if result == "year":
            (GENERATED / "year_facts.md").write_text(head + year_facts(folder))
        if result in ("study", "four_units", "diesel", "second_site"):
            (GENERATED / f"{result}_gains.md").write_text(
                head + gains_table(folder / "adaptive"))
        if result == "diesel":
            (GENERATED / "diesel_runs.md").write_text(head + runs_table(folder))
        print(f"{result}: from {folder}")
    if "second_site_week" in args.only:  # droopmpc data's figure, from the data alone
        out = CACHE / "second_site_week.png"
        out.unlink(missing_ok=True)  # the command never overwrites; this cache is ours
        cmd = [sys.executable, "-m", "cosim.cli", *DRAWN["second_site_week"], str(out)]
        print("$", " ".join(cmd[2:]), flush=True)
        subprocess.run(cmd, cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
        shutil.copyfile(out, FIGURES / "second_site_week.png")
    if "forecast_day" in args.only:  # drawn from the data and the forecaster alone
        out = CACHE / "forecast_day"
        out.mkdir(parents=True, exist_ok=True)
        subprocess.run([sys.executable, "scripts/plot_forecast_day.py", "--out", str(out)],
                       cwd=ROOT, check=True)
        shutil.copyfile(out / "forecast_day.png", FIGURES / "forecast_day.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
