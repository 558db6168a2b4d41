"""What a run folder may become: the policy of new, resume, restart and reuse.

A request (the settings, a configuration and hours) meets a folder that is new, holds an
incomplete run, or a complete one. This module decides, before anything is
written, whether the request may start, continue, extend, restart or reuse the
run there, and refuses with one line naming what differs; then it writes the
folder's claim (``run.json``), ``config.toml`` and ``provenance.json``. The
closed loop itself (:mod:`cosim.engine.loop`) only appends steps.

- **new**: an empty folder, or ``restart`` of an incomplete run of ours (a
  complete run is never discarded);
- **resume**: the run's stored settings, configuration and plant (the FMU's
  sources: :meth:`plant.protocol.PlantFactory.identity`); a request
  that gives any of them must equal them, except ``[run] hours``: more hours
  extend the run (also a complete one), fewer than done are refused;
- **reuse**: a complete run of the same request is returned untouched
  (``reuse_complete``: a study or campaign asked again).
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.metadata
import platform
import subprocess
from pathlib import Path

from plant import FMUFactory, PlantFactory

from ..config import ExperimentConfig
from ..errors import RunFolderError
from .folders import RunFolder, atomic_write

# the files of a run folder; claimed in run.json when the run starts
RUN_FILES = ("config.toml", "provenance.json", "steps.csv", "plant.csv.gz", "checkpoint",
             "metrics.json", "fig3.png", "fig3.pdf")


def provenance(cfg: ExperimentConfig, plant: PlantFactory, configuration: str,
               data: dict | None = None) -> dict:
    """What a run was made with: versions, seed, plant (the FMU and its digests:
    :meth:`~plant.protocol.PlantFactory.provenance`), git revision, configuration
    digest and, for a user's data files, what was read from each (``data``:
    :meth:`sitedata.data.MicrogridData.summary`: digest, span, step, zone, samples
    filled across gaps)."""
    return dict(gains=configuration, seed=cfg.forecast.seed, **plant.provenance(),
                **made_with(), config_sha256=sha256_text(cfg.to_toml()), data=data or {})


def made_with(packages: tuple[str, ...] = ()) -> dict:
    """The code a result was made with: git revision, whether the checkout differed
    from it, Python, platform and package versions (``packages`` beside the usual)."""
    versions = {}
    for pkg in ("numpy", "scipy", "pandas", "casadi", "pyscipopt", "fmpy", "statsmodels",
                "matplotlib", "gurobipy", *packages):
        with contextlib.suppress(importlib.metadata.PackageNotFoundError):
            versions[pkg] = importlib.metadata.version(pkg)
    try:
        rev = _git("rev-parse", "HEAD") or None
        dirty = code_changed() if rev else None
    except (OSError, subprocess.SubprocessError):
        rev, dirty = None, None
    return dict(git_revision=rev, git_dirty=dirty, python=platform.python_version(),
                platform=platform.platform(), packages=versions)


# untracked files that could be code the run imported or built: a results folder
# inside the checkout (droopmpc campaign --out controllers) holds none of these
CODE_PATTERNS = ("*.py", "*.c", "*.h", "*.in", "*.xml", "CMakeLists.txt", "*.cmake")


def _git(*args: str, cwd: Path = Path(__file__).parent) -> str:
    return subprocess.run(["git", *args], capture_output=True, text=True, cwd=cwd,
                          timeout=5, check=True).stdout.strip()


def code_changed(checkout: Path = Path(__file__).parent) -> bool:
    """Whether the checkout's code differs from its commit: a tracked file changed,
    or an untracked file that could be code (CODE_PATTERNS, not ignored). Results,
    configurations and figures written inside the checkout do not count: what a
    run read of them is recorded in its own folder."""
    top = Path(_git("rev-parse", "--show-toplevel", cwd=checkout))
    return bool(_git("status", "--porcelain", "--untracked-files=no", cwd=top)
                or _git("ls-files", "--others", "--exclude-standard", "--", *CODE_PATTERNS,
                        cwd=top))


def sha256_text(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()


def plant_of(plant: PlantFactory | None) -> PlantFactory | type[FMUFactory]:
    """The plant a request runs on: ``plant``, or the configuration's FMU, whose
    identity (its sources' digest) is known before it is built."""
    return plant if plant is not None else FMUFactory


def request(cfg: ExperimentConfig, configuration: str, plant: PlantFactory | None = None,
            read: dict | None = None) -> dict:
    """What a run folder's results depend on, as stored in run.json. ``read``: what
    the run read of its data files (:meth:`sitedata.data.MicrogridData.summary`),
    whose digests are of the very bytes its series came from; without it, the
    files' digests now."""
    text = cfg.to_toml()
    digests = cfg.data.digests()
    if read:
        digests = {name: read[name]["sha256"] if name in read else d
                   for name, d in digests.items()}
    return dict(gains=configuration, hours=cfg.run.hours, config_sha256=sha256_text(text),
                **plant_of(plant).identity(), config=text, data_sha256=digests)


def config_differences(old: ExperimentConfig, new: ExperimentConfig,
                       ignore: tuple[str, ...] = (), label: str = "run") -> list[str]:
    """``[section] key (run: a, requested: b)`` for every setting that differs
    (``ignore``: ``section.key`` names; ``label`` names the old side)."""
    a, b = old.to_dict(), new.to_dict()
    out = []
    for sec in a:
        for key in dict.fromkeys([*a[sec], *b[sec]]):
            va, vb = a[sec].get(key), b[sec].get(key)
            if f"{sec}.{key}" in ignore or va == vb:
                continue
            if key == "unit":
                out += _unit_differences(va, vb, label)
            else:
                out.append(f"[{sec}] {key} ({label}: {va!r}, requested: {vb!r})")
    return out


def _unit_differences(a: list[dict], b: list[dict], label: str) -> list[str]:
    """``unit <name> <field> (run: a, requested: b)`` per differing field of the same
    units; the unit lists themselves where the units are not the same ones."""
    names_a, names_b = [(t["name"], t["kind"]) for t in a], [(t["name"], t["kind"]) for t in b]
    if names_a != names_b:
        def show(ts):
            return ", ".join(f"{n} ({k})" for n, k in ts)
        return [f"the units ({label}: {show(names_a)}; requested: {show(names_b)})"]
    return [f"unit {ta['name']} {k} ({label}: {ta[k]!r}, requested: {tb[k]!r})"
            for ta, tb in zip(a, b, strict=True) for k in ta if ta[k] != tb[k]]


def data_changes(recorded: dict[str, str], now: dict[str, str], cfg: ExperimentConfig,
                 since: str) -> list[str]:
    """``the <name> file <path> is missing`` or ``... changed since <since> (SHA-256
    differs)`` for each data file of ``cfg`` whose digest ``now`` is not the one
    ``recorded`` (:meth:`~cosim.config.DataSettings.digests` of both)."""
    out = []
    for name, digest in now.items():
        if name in recorded and recorded[name] != digest:
            out.append(f"the {name} file {cfg.data.files().get(name, name)} " +
                       ("is missing" if digest == "missing"
                        else f"changed since {since} (SHA-256 differs)"))
    return out


def differences(folder: RunFolder, st: dict, cfg: ExperimentConfig | None,
                configuration: str | None, plant: PlantFactory | None = None
                ) -> tuple[list[str], ExperimentConfig]:
    """How the run in ``folder`` differs from a request, hours aside (the configuration, an edited
    config.toml, the plant, every setting); and the run's own configuration."""
    folder.check_format(st)
    req = st.get("request") or {}
    if "config" not in req or sha256_text(req["config"]) != req.get("config_sha256"):
        raise RunFolderError(f"{folder.path / 'run.json'} does not hold the run's "
                             "configuration: the run can be neither resumed nor reused; "
                             "start over with --restart")
    old = ExperimentConfig.from_stored(req["config"])
    diff = []
    if configuration is not None and configuration != st.get("gains"):
        # run.json keeps a run's configuration under "gains" (every run folder's format)
        diff.append(f"--configuration {configuration} (the run's configuration is "
                    f"{st.get('gains')})")
    with contextlib.suppress(FileNotFoundError):  # a kill before it was written: rewritten
        if sha256_text((folder.path / "config.toml").read_text(errors="replace")) != req[
                "config_sha256"]:
            diff.append("config.toml was changed after the run started (SHA-256 differs "
                        "from run.json; restore it)")
    why = plant_of(plant).changed(req)
    if why:
        diff.append(why)
    diff += data_changes(req.get("data_sha256", {}), old.data.digests(), old,
                         "the run started")
    if cfg is not None:
        diff += config_differences(old, cfg, ignore=("run.hours",))
    return diff, old


def resumed(folder: RunFolder, st: dict | None, cfg: ExperimentConfig | None,
            configuration: str | None, hours: float | None, plant: PlantFactory | None = None
            ) -> tuple[ExperimentConfig, str]:
    """The configuration a resumed run continues with; refuses what it cannot honour."""
    path = folder.path
    if st is None:
        raise RunFolderError(f"{path} holds no run to resume; start one without --resume")
    diff, old = differences(folder, st, cfg, configuration, plant)
    if diff:
        raise RunFolderError(f"the run in {path} differs from this request: "
                             f"{'; '.join(diff[:3])}{' ...' if len(diff) > 3 else ''}. A "
                             "resumed run keeps its settings, configuration and plant: use "
                             "another --out, or start over with --restart")
    if cfg is not None and hours is None and cfg.run.hours != old.run.hours:
        hours = cfg.run.hours
    done_h = st.get("steps_done", 0) * old.microgrid.dT
    if hours is not None and hours != old.run.hours:
        if hours < done_h:
            raise RunFolderError(f"--hours {hours:g} is less than the {done_h:g} h the run in "
                                 f"{path} has done already")
        return old.with_hours(hours), st["gains"]
    if st.get("status") == "complete":
        raise RunFolderError(f"the run in {path} is already complete (give --hours above "
                             f"{old.run.hours:g} to extend it)")
    return old, st["gains"]


def reusable(folder: RunFolder, st: dict | None, cfg: ExperimentConfig, configuration: str | None,
             resume: bool, plant: PlantFactory | None = None) -> bool:
    """True if ``folder`` holds a complete run of this very request (to be returned
    untouched); RunFolderError if it holds a complete run of another request
    (unless ``resume`` asks to extend it by more hours)."""
    if st is None or st.get("status") != "complete":
        return False
    diff, old = differences(folder, st, cfg, configuration, plant)
    old_hours = old.run.hours
    if not diff and old_hours == cfg.run.hours:
        return True
    if diff or not (resume and cfg.run.hours > old_hours):
        diff += [f"[run] hours (run: {old_hours!r}, requested: {cfg.run.hours!r})"
                 ] if old_hours != cfg.run.hours else []
        raise RunFolderError(
            f"{folder.path} holds a complete run for another request: "
            f"{'; '.join(diff[:3])}; use another --out"
            + (" (or --resume to extend it)" if cfg.run.hours > old_hours else ""))
    return False


def check_new(folder: RunFolder, st: dict | None, restart: bool) -> None:
    """Refuse to start a new run over what ``folder`` holds: any run without
    ``restart``, and a complete one always."""
    if st is None:
        return
    if not restart:
        raise RunFolderError(
            f"{folder.path} already holds a run (status {st.get('status')}); "
            "continue it with --resume, start it over with --restart, or use "
            "another --out")
    if st.get("status") == "complete":
        raise RunFolderError(f"{folder.path} holds a complete run, which --restart "
                             "never discards; use another --out")


def check_request(folder: RunFolder, cfg: ExperimentConfig, configuration: str, resume: bool,
                  restart: bool) -> None:
    """Everything :func:`cosim.engine.loop.run` would refuse for this request before
    it runs, touching nothing: a study checks its runs so before it writes its own
    folder, and a refused request leaves both as they were."""
    st = folder.status()
    if reusable(folder, st, cfg, configuration, resume):
        return
    if resume:
        resumed(folder, st, cfg, configuration, None)  # refuses a missing run too
    else:
        check_new(folder, st, restart)


def begin(folder: RunFolder, st: dict | None, cfg: ExperimentConfig, configuration: str,
          plant: PlantFactory, resume: bool, restart: bool, data: dict | None = None):
    """Claim the folder for the run (everything checked first, then touched) and
    return the verified checkpoint to continue from (None: from step 0)."""
    if resume:
        verified = folder.verify_checkpoint()
        recorded = max(int(st.get("steps_done", 0) or 0), folder.steps_recorded())
        if verified is None and recorded > 0:
            # without a checkpoint the plant's state at the last step is lost; starting
            # from step 0 would cut and recompute what the tables hold
            raise RunFolderError(
                f"the run in {folder.path} has {recorded} steps but no checkpoint "
                f"({folder.checkpoint_dir} is missing), so it cannot continue where it "
                "stopped; nothing was changed. Start it over with --restart")
        folder.may_write(*RUN_FILES)
        # everything checked: now touch
        folder.cut_to_checkpoint(verified[0] if verified else None)
        if cfg.run.hours != st["request"]["hours"]:
            ext = st.get("hours_history", [st["request"]["hours"]])
            folder.set_status(request=request(cfg, configuration, plant, data),
                              hours_history=[*ext, cfg.run.hours])
        atomic_write(folder.path / "config.toml", cfg.to_toml().encode())
        if not (folder.path / "provenance.json").is_file():  # killed before it was written
            folder.write_json("provenance.json", provenance(cfg, plant, configuration, data))
        folder.set_status(status="running", error=None, steps=cfg.steps,
                          resumed_at=[*st.get("resumed_at", []),
                                      int(verified[0]["k_done"]) if verified else 0])
        return verified
    check_new(folder, st, restart)
    if st is not None:
        folder.remove_own_files()
    folder.may_write(*RUN_FILES)
    folder.set_status(status="running", gains=configuration, steps=cfg.steps, steps_done=0,
                      request=request(cfg, configuration, plant, data), files=list(RUN_FILES))
    atomic_write(folder.path / "config.toml", cfg.to_toml().encode())
    folder.write_json("provenance.json", provenance(cfg, plant, configuration, data))
    return None
