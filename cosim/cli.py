"""droopmpc: run, compare and inspect the adaptive-droop minmax MPC co-simulation.

  droopmpc study --out DIR [--hours H] [--config F] [--resume | --restart]
  droopmpc run --configuration NAME --out DIR [--hours H]
               [--config F]
  droopmpc run --out DIR --resume [--hours H]   continue a stopped run (or extend it)
  droopmpc run --configuration NAME --out DIR --restart
                                             discard an incomplete run, start over
  droopmpc campaign --out DIR [--config F] [--scheduler ADDRESS] [--workers N] [--resume]
                    [--quiet]            many windows x configurations on a Dask cluster
  droopmpc plot DIR [--plant TABLE]          redraw the plots of a run, study or campaign
  droopmpc data [--config F] [--figure PNG]  PV and load a run would be fed [and one week]
  droopmpc config                            print the default configuration (TOML)
  droopmpc build-fmu [--config F] [--plant P] build the plant FMU (of F's topology), print its path
  droopmpc validate DIR [--plant TABLE]      synchronized-motion check of a saved run
  droopmpc zoom DIR --out DIR [--intervals 1,5-8] [--window S] [--T-ramp S] [--workers N]
                    a saved run's updates through the phasor and the detailed plant
  droopmpc sensitivity --out DIR             gain / filter / reactance sweep of the plant
  droopmpc ramps --out DIR [--quick]         how long an update's ramp (T_ramp) should be
  droopmpc plant-serve --config F --bench B [--protocol P] [--port N] [--speed S] [--hold S]
                    [--start-wait S] [--model M] [--faults F] [--out DIR]
                    the virtual lab: the plant FMU on the wall clock behind Modbus or OPC UA
  droopmpc serve --configuration NAME --bench B --out DIR [--config F] [--protocol P]
                 [--port N] [--speed S]    the controller on the wall clock, over the bench
  droopmpc link-study --bench B --out DIR [--quick]
                    energy and reliability against the link's delay and loss
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

from .errors import USER_ERRORS, Interrupted, UserError


def _config(args):
    """The --config file (or None), with --hours applied."""
    from .config import ExperimentConfig

    if not args.config:
        return None
    return ExperimentConfig.from_toml(args.config).with_hours(getattr(args, "hours", None))


def _check_flags(args) -> None:
    if args.resume and args.restart:
        raise UserError("--resume and --restart exclude each other")
    if args.hours is not None and (args.hours != args.hours or args.hours <= 0):
        raise UserError(f"--hours = {args.hours!r} must be a positive number of hours")


def _bar(p) -> None:
    width = 30
    filled = int(width * p.k / p.steps)
    eta = p.eta()
    eta_text = f"{eta:5.1f} s" if eta is not None else "  --   "
    print(f"\r[{'#' * filled}{'.' * (width - filled)}] {p.k}/{p.steps}  ETA {eta_text}  "
          f"last solve {p.last_solve:.3f} s ({p.path})   ", end="", file=sys.stderr, flush=True)


def warn_unsolved(name: str, m: dict, run_dir: Path) -> None:
    """Say on stderr when steps were not solved as planned (the run still completed),
    and name the steps a time limit cut short: their plans depend on the machine's
    speed, so a re-run or a resume may not reproduce them bit for bit."""
    from .engine.schema import decided
    from .engine.schema import paths as known

    paths = m.get("paths", {})
    fell = {p: paths[p] for p in known() if p not in decided() and paths.get(p)}
    if fell:
        total = sum(paths.values())
        detail = ", ".join(f"{p}: {n}" for p, n in fell.items())
        print(f"droopmpc: warning: {name}: {sum(fell.values())} of {total} steps were not "
              f"solved to optimality ({detail}); see the 'path' and 'message' columns of "
              "steps.csv", file=sys.stderr)
    if paths.get("time_limit"):
        with open(run_dir / "steps.csv", newline="") as fh:
            cut = [row["k"] for row in csv.DictReader(fh) if row.get("path") == "time_limit"]
        shown = ", ".join(cut[:10]) + (" ..." if len(cut) > 10 else "")
        print(f"droopmpc: warning: {name}: steps k = {shown} ended on the [solver] "
              "time_limit: their plans depend on this machine's speed, so a re-run or "
              "--resume may differ there (a work limit in [solver] options does not)",
              file=sys.stderr)


def cmd_run(args) -> int:
    from .studies.closed_loop import run

    _check_flags(args)
    if not args.resume and args.configuration is None:
        raise UserError("--configuration is required for a new run (adaptive, fixed, ...: "
                        "droopmpc run --help lists them)")
    _campaign_note(_config(args))
    folder = run(_config(args), args.configuration, args.out, resume=args.resume,
                 restart=args.restart, progress=None if args.quiet else _bar,
                 hours=args.hours)
    if not args.quiet:
        print(file=sys.stderr)
    m = json.loads((folder.path / "metrics.json").read_text())
    name = (folder.status() or {}).get("gains")  # run.json's key for the configuration
    warn_unsolved(f"{name} run", m, folder.path)
    print(f"{name}: PV {m['pv_energy_puh']:.3f} pu h, FC {m['fc_energy_puh']:.3f} pu h, "
          f"solve mean {m['solve_time_mean_s']:.3f} s / max {m['solve_time_max_s']:.3f} s; "
          f"results in {folder.path}")
    return 0


def cmd_study(args) -> int:
    from .config import ExperimentConfig
    from .studies.study import study

    _check_flags(args)
    cfg = _config(args) or ExperimentConfig().with_hours(args.hours)
    _campaign_note(cfg)
    metrics = study(cfg, args.out, resume=args.resume, restart=args.restart, quiet=args.quiet)
    for g, m in metrics.items():
        warn_unsolved(f"{g} run", m, Path(args.out) / g)
    print((Path(args.out) / "table.md").read_text())
    print(f"results in {args.out} (metrics.json, table.md, study.png, adaptive/, fixed/)")
    return 0


def _campaign_note(cfg) -> None:
    from .config import CampaignSettings

    if cfg is not None and cfg.campaign != CampaignSettings():
        print("droopmpc: note: [campaign] is read by 'droopmpc campaign' only; this "
              "command does not use it", file=sys.stderr)


def cmd_campaign(args) -> int:
    from .studies.campaign import campaign

    cfg = _config(args)
    if cfg is not None:
        from .config import DataSettings, RunSettings

        unused = [k for k, a, b in (("[data] start", cfg.data.start, DataSettings().start),
                                    ("[run] hours", cfg.run.hours, RunSettings().hours))
                  if a != b]
        if unused:
            print(f"droopmpc: note: {' and '.join(unused)} {'is' if len(unused) == 1 else 'are'}"
                  " not used by a campaign: each task starts at its window start and runs "
                  "[campaign] window_hours", file=sys.stderr)
    outcomes = campaign(cfg, args.out, scheduler=args.scheduler, workers=args.workers,
                        resume=args.resume, quiet=args.quiet)
    out = Path(args.out)
    print((out / "summary.md").read_text())
    failed = [o for o in outcomes if o.result["status"] != "complete"]
    print(f"results in {out} (windows.csv, summary.md, campaign.png, reliability.png, "
          "runs/)")
    if failed:
        first = failed[0]
        print(f"droopmpc: {len(failed)} of {len(outcomes)} tasks failed (first: "
              f"{first.task.folder}: {first.result['error']}); see windows.csv, and re-run "
              "them with --resume", file=sys.stderr)
        return 1
    return 0


def cmd_plot(args) -> int:
    from .analyses.plots import plot_run, plot_study
    from .config import ExperimentConfig
    from .engine.folders import RunFolder

    path = Path(args.dir)
    from .bench.report import is_served, plot_served

    if is_served(path):
        made = plot_served(path, args.plant)
    elif args.plant is not None:
        raise UserError(f"--plant is for a served run's folder; {path} is not one")
    elif (path / "campaign.json").is_file():
        from .studies.campaign import CampaignFolder, replot

        made = replot(CampaignFolder(path))
    elif (path / "adaptive").is_dir() and (path / "fixed").is_dir():
        folders = {g: RunFolder(path / g) for g in ("adaptive", "fixed")}
        cfg = ExperimentConfig.from_run_folder(path / "adaptive")
        made = plot_study(folders, cfg, path)
        for f in folders.values():
            made += plot_run(f, cfg)
    elif (path / "config.toml").is_file():
        made = plot_run(RunFolder(path), ExperimentConfig.from_run_folder(path))
    else:
        raise UserError(f"{path} is neither a run folder nor a study folder")
    for p in made:
        print(p)
    return 0


def cmd_config(args) -> int:
    from .config import ExperimentConfig

    print(ExperimentConfig().to_toml(), end="")
    return 0


def cmd_build_fmu(args) -> int:
    from plant.build import build_fmu
    from plant.models import named

    cfg = _config(args)
    # without --config: the committed sources of the paper's microgrid,
    # build/fmu/<model>.fmu; with it: the generated sources of its topology,
    # build/fmu/<model>-<digest>.fmu
    print(build_fmu(force=args.force, topology=cfg.topology if cfg else None,
                    model=named(args.plant).folder))
    return 0


def cmd_data(args) -> int:
    from .analyses.data_report import report
    from .config import ExperimentConfig

    cfg = _config(args) or ExperimentConfig()
    print(report(cfg, Path(args.figure) if args.figure else None))
    return 0


def cmd_validate(args) -> int:
    from .analyses.validate import validate
    from .bench.report import is_served, validate_served

    if is_served(Path(args.dir)):
        summary = validate_served(Path(args.dir), args.plant)
    elif args.plant is not None:
        raise UserError(f"--plant is for a served run's folder; {args.dir} is not one")
    else:
        summary = validate(Path(args.dir))
    print(summary)
    return 0


def cmd_zoom(args) -> int:
    from .studies.zoom import ZoomSettings, parse_intervals, zoom

    settings = ZoomSettings(
        intervals=parse_intervals(args.intervals) if args.intervals else None,
        window=args.window, T_ramp=args.T_ramp)
    print(zoom(Path(args.dir), Path(args.out), settings, workers=args.workers))
    return 0


def cmd_sensitivity(args) -> int:
    from .studies.sensitivity import sensitivity

    print(sensitivity(Path(args.out), quick=args.quick, workers=args.workers))
    return 0


def cmd_ramps(args) -> int:
    from .studies.ramps import ramps

    print(ramps(Path(args.out), quick=args.quick, workers=args.workers))
    return 0


def _bench(args, cfg):
    from plant.bench import Bench, BenchError

    if args.speed is not None and not (args.speed == args.speed and 1e-3 <= args.speed <= 1e5):
        raise UserError(f"--speed = {args.speed!r} must be in [0.001, 100000] plant seconds "
                        "per wall second")
    try:
        bench = Bench.load(args.bench, cfg.topology, protocol=args.protocol, port=args.port)
        if args.speed is not None:
            from dataclasses import replace

            bench = replace(bench, serve=replace(bench.serve, speed=args.speed))
    except BenchError as exc:
        raise UserError(str(exc)) from None
    return bench


def cmd_plant_serve(args) -> int:
    from .bench.lab import Lab
    from .config import ExperimentConfig

    cfg = _config(args) or ExperimentConfig().with_hours(args.hours)
    bench = _bench(args, cfg)
    if args.hold != args.hold or not 0.0 <= args.hold <= 3600.0:
        raise UserError(f"--hold = {args.hold!r} must be in [0, 3600] wall seconds")
    if args.start_wait != args.start_wait or not 0.0 <= args.start_wait <= 3600.0:
        raise UserError(f"--start-wait = {args.start_wait!r} must be in [0, 3600] wall seconds")
    lab = Lab(cfg, bench, speed=bench.serve.speed, hold=args.hold, model=args.model,
              faults=args.faults, out=args.out, quiet=args.quiet, start_wait=args.start_wait)
    print(f"plant-serve: {lab.run()}")
    return 0


def cmd_link_study(args) -> int:
    from plant.bench import BenchError

    from .studies.links import link_study

    try:
        print(link_study(Path(args.out), Path(args.bench), _config(args),
                         configuration=args.configuration, quick=args.quick))
    except BenchError as exc:
        raise UserError(str(exc)) from None
    return 0


def cmd_serve(args) -> int:
    from .bench.serve import serve
    from .config import ExperimentConfig

    cfg = _config(args) or ExperimentConfig().with_hours(args.hours)
    bench = _bench(args, cfg)
    print(f"serve: {serve(cfg, args.configuration, bench, args.out, quiet=args.quiet)}")
    return 0


def _bench_options(parser) -> None:
    parser.add_argument("--config", help="experiment TOML (default: the paper's study)")
    parser.add_argument("--hours", type=float, default=None, help="override [run] hours")
    parser.add_argument("--bench", required=True,
                        help="bench file: the signal map with optional [link] and [serve] "
                             "(examples/bench/paper.toml)")
    parser.add_argument("--protocol", choices=("modbus", "opcua"), default=None,
                        help="override [link] protocol")
    parser.add_argument("--port", type=int, default=None, help="override [link] port")
    parser.add_argument("--speed", type=float, default=None,
                        help="plant seconds per wall second (override [serve] speed; 1800: "
                             "one 30-min interval per second)")
    parser.add_argument("--quiet", action="store_true", help="no event lines")


def make_parser() -> argparse.ArgumentParser:
    from plant.models import MODELS

    from .config import configurations

    known = configurations()

    p = argparse.ArgumentParser(prog="droopmpc", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="command", required=True)

    r = sub.add_parser("run", help="one closed-loop run")
    r.add_argument("--configuration", "--gains", dest="configuration", choices=tuple(known),
                   metavar="NAME",
                   help="the configuration: a controller with its gain mode and forecast "
                        "(required for a new run; with --resume it must be the run's; "
                        "--gains is the same option): " + "; ".join(f"{c.name}, {c.summary}"
                                                           for c in known.values()))
    r.add_argument("--hours", type=float, default=None,
                   help="override [run] hours (with --resume: extend or shorten the run)")
    r.add_argument("--out", required=True, help="run folder")
    r.add_argument("--config", help="experiment TOML (see 'droopmpc config')")
    r.add_argument("--resume", action="store_true", help="continue a stopped run")
    r.add_argument("--restart", action="store_true",
                   help="discard the incomplete run in --out and start it over")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.set_defaults(func=cmd_run)

    s = sub.add_parser("study", help="fixed vs adaptive, with the comparison table")
    s.add_argument("--out", required=True)
    s.add_argument("--hours", type=float, default=None)
    s.add_argument("--config")
    s.add_argument("--resume", action="store_true", help="continue stopped runs")
    s.add_argument("--restart", action="store_true",
                   help="discard incomplete runs in --out and start them over")
    s.add_argument("--quiet", action="store_true")
    s.set_defaults(func=cmd_study)

    ca = sub.add_parser("campaign", help="many windows x configurations on a Dask cluster")
    ca.add_argument("--out", required=True, help="campaign folder")
    ca.add_argument("--config", help="experiment TOML; its [campaign] section names the "
                                     "windows and configurations")
    ca.add_argument("--scheduler", help="address of a running Dask scheduler "
                                        "(tcp://host:port); default: a local cluster")
    ca.add_argument("--workers", type=int, default=None,
                    help="worker processes of the local cluster (default: the cores)")
    ca.add_argument("--resume", action="store_true",
                    help="continue a campaign: reuse complete tasks, re-run the others")
    ca.add_argument("--quiet", action="store_true", help="no progress line")
    ca.set_defaults(func=cmd_campaign)

    pl = sub.add_parser("plot", help="redraw plots from saved results")
    pl.add_argument("dir")
    pl.add_argument("--plant", type=Path, default=None,
                    help="for a served run: the plant's record (the lab's plant.csv.gz)")
    pl.set_defaults(func=cmd_plot)

    da = sub.add_parser("data", help="what the plant will be fed: spans, energies, a week")
    da.add_argument("--config", help="experiment TOML (default: the shipped data)")
    da.add_argument("--figure", help="also draw the week from the run's start into this "
                                     "new .png, .pdf or .svg (never overwritten)")
    da.set_defaults(func=cmd_data)

    c = sub.add_parser("config", help="print the default experiment configuration")
    c.set_defaults(func=cmd_config)

    b = sub.add_parser("build-fmu", help="build the plant FMU and print its path")
    b.add_argument("--force", action="store_true")
    b.add_argument("--config", help="experiment TOML: the FMU of its [[microgrid.unit]] "
                                    "topology (default: the paper's)")
    b.add_argument("--plant", choices=[m.name for m in MODELS], default=MODELS[0].name,
                   help="which plant model (default: %(default)s)")
    b.set_defaults(func=cmd_build_fmu)

    v = sub.add_parser("validate", help="synchronized-motion validation of a saved run")
    v.add_argument("dir")
    v.add_argument("--plant", type=Path, default=None,
                   help="for a served run: the plant's record (the lab's plant.csv.gz)")
    v.set_defaults(func=cmd_validate)

    z = sub.add_parser("zoom", help="replay a saved run's updates through the phasor and "
                                    "the detailed plant and compare them")
    z.add_argument("dir", help="a run or study folder")
    z.add_argument("--out", required=True, help="a new or empty folder")
    z.add_argument("--intervals", help="the updates to replay, e.g. 1,5-8,20 (default: "
                                       "every update, 1 .. the run's last interval)")
    z.add_argument("--window", type=float, default=60.0,
                   help="seconds after each update (default 60; at most the MPC interval)")
    z.add_argument("--T-ramp", dest="T_ramp", type=float, default=None,
                   help="replay with this ramp time, s (default: the run's [plant] T_ramp; "
                        "0 for stepped updates)")
    z.add_argument("--workers", type=int, default=None,
                   help="worker processes (default: the cores)")
    z.set_defaults(func=cmd_zoom)

    se = sub.add_parser("sensitivity", help="sweep gains, filters and reactances")
    se.add_argument("--out", required=True)
    se.add_argument("--quick", action="store_true", help="a coarse grid (for tests)")
    se.add_argument("--workers", type=int, default=None)
    se.set_defaults(func=cmd_sensitivity)

    ra = sub.add_parser("ramps", help="sweep T_ramp against the gains and X for an update")
    ra.add_argument("--out", required=True, help="a new or empty folder")
    ra.add_argument("--quick", action="store_true", help="a coarse grid (for tests)")
    ra.add_argument("--workers", type=int, default=None)
    ra.set_defaults(func=cmd_ramps)

    ps = sub.add_parser("plant-serve", help="the virtual lab: the plant FMU on the wall "
                                            "clock behind a Modbus TCP or OPC UA server")
    _bench_options(ps)
    ps.add_argument("--hold", type=float, default=0.0,
                    help="wall seconds to wait at each interval boundary for the "
                         "controller's step (default 0: never, as a real plant)")
    ps.add_argument("--start-wait", dest="start_wait", type=float, default=0.0,
                    help="wall seconds to wait at the start for the controller's first step "
                         "(default 0)")
    ps.add_argument("--model", choices=[m.name for m in MODELS], default=MODELS[0].name,
                    help="which plant model (default: %(default)s)")
    ps.add_argument("--faults", help="a fault file: what the lab gets wrong and when")
    ps.add_argument("--out", default=None, help="keep the lab's record here (and continue "
                                               "from it after a kill)")
    ps.set_defaults(func=cmd_plant_serve,
                    to_continue="; with --out, start it again on the same folder to continue")

    sv = sub.add_parser("serve", help="a configured controller on the wall clock, driving "
                                      "a plant over the bench link")
    _bench_options(sv)
    sv.add_argument("--configuration", required=True, choices=tuple(known), metavar="NAME",
                    help="the configuration: " + ", ".join(known))
    sv.add_argument("--out", required=True, help="the served run's folder (started again "
                                                 "on it, serve continues the run)")
    sv.set_defaults(func=cmd_serve, to_continue="; start it again on the same --out to continue")

    ls = sub.add_parser("link-study", help="the closed loop against the bench link's delay "
                                           "and loss, each case a lab and a served run")
    ls.add_argument("--out", required=True, help="a new or empty folder")
    ls.add_argument("--bench", required=True, help="bench file whose Modbus map the cases "
                                                   "use (examples/bench/paper.toml)")
    ls.add_argument("--config", help="experiment TOML (default: the paper's study)")
    ls.add_argument("--configuration", choices=tuple(known), default="adaptive",
                    metavar="NAME", help="the configuration served (default: adaptive)")
    ls.add_argument("--quick", action="store_true", help="2 h and four cases (for tests)")
    ls.set_defaults(func=cmd_link_study)
    return p


def main(argv: list[str] | None = None) -> int:

    args = make_parser().parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")  # the CLI draws into files; a library import leaves it alone
    try:
        return int(args.func(args) or 0)
    except USER_ERRORS as exc:
        print(f"\ndroopmpc: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        # the file system refused (read-only, immutable, full, a name too long):
        # one line naming the file; what was finished before stays as it was
        where = f" {exc.filename}" if exc.filename else ""
        print(f"\ndroopmpc: error: cannot write or read{where}: {exc.strerror or exc}",
              file=sys.stderr)
        return 2
    except Interrupted as exc:
        print(f"\ndroopmpc: interrupted by signal {exc.signum}{_how_to_continue(args)}",
              file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print(f"\ndroopmpc: interrupted{_how_to_continue(args)}", file=sys.stderr)
        return 130


def _how_to_continue(args) -> str:
    """Only a command that can resume is told to, and how."""
    if hasattr(args, "resume"):
        return "; continue with --resume"
    return getattr(args, "to_continue", "")


if __name__ == "__main__":
    sys.exit(main())
