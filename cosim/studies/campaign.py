"""Campaigns: many windows x configurations of the closed loop, on a Dask cluster.

``droopmpc campaign --out DIR`` runs every task of ``[campaign]`` (one window
start x one configuration) as a normal run folder,
``DIR/runs/<configuration>/<YYYYmmddTHHMM>/``, written by the same
:func:`cosim.engine.loop.run` as ``droopmpc run`` with its ``metrics.json`` (its
Fig. 3 on demand: ``droopmpc plot`` on the task's folder): a task's configuration is the
campaign's with ``[data] start`` = the window start, ``[run] hours`` =
``window_hours`` and ``[campaign]`` at its defaults (a single run does not read
it), so ``droopmpc run --config DIR/runs/<c>/<w>/config.toml`` reproduces the
task bit for bit, and the forecast seed derives from the run seed, the window
start and k (:class:`sitedata.forecast.Forecaster`). Every window starts from
the configured initial state (``[microgrid] x_0``, ``delta_F_0``): the windows
are independent samples of the weather, not one long run.

The tasks go to ``dask.distributed``: a ``LocalCluster`` of single-threaded
worker processes by default, or the scheduler the user names (its workers must
have this project installed and see ``DIR`` at the same path, e.g. on a shared
file system). A worker that dies mid-task costs nothing but time: the scheduler
hands the task to another worker, which resumes the run folder from its last
checkpoint (a resumed run is bit-identical to an uninterrupted one; the folder's
lock keeps two writers apart).

Outputs: ``windows.csv`` (one row per task, every key of its ``metrics.json``,
flattened), ``summary.md`` (totals per configuration; each configuration
against ``fixed`` as the mean per-window difference with a seeded 95 %
bootstrap interval) and ``campaign.png`` (the per-window differences against the
window's available PV) and ``reliability.png`` (each configuration's FC energy
against its shed load and limit violations, with bootstrap intervals). Calling
again with ``--resume`` recomputes nothing that is complete for the same request
(checked by digest), re-runs failed and incomplete tasks and leaves
``windows.csv`` byte-identical when nothing changed.
"""

from __future__ import annotations

import contextlib
import json
import sys
import time
import tomllib
from dataclasses import asdict, replace
from pathlib import Path

import matplotlib

from sitedata.sources import DataError

from ..analyses.plots import plot_box, plot_campaign, plot_reliability
from ..analyses.report import write_metrics
from ..analyses.windows import Outcome, Task, summary_markdown, windows_csv
from ..config import CampaignSettings, DataSettings, ExperimentConfig
from ..engine import loop
from ..engine.cluster import check_scheduler, check_workers, close, connect
from ..engine.folders import OwnedFolder, RunFolder, atomic_write, io_message
from ..engine.policy import config_differences, data_changes, differences, sha256_text
from ..engine.signals import stop_on_signals
from ..errors import USER_ERRORS, ConfigError, RunFolderError

CAMPAIGN_FILES = ("runs", "windows.csv", "summary.md", "campaign.png", "reliability.png",
                  "box.png")
# [campaign] keys a resumed campaign may change: they add or drop tasks, or only
# change how the summary resamples; the others would change what a task is
MAY_CHANGE = ("windows", "starts", "configurations", "bootstrap_seed")
# what each task sets for itself: the window start and window_hours
NOT_USED = ("data.start", "run.hours")


class CampaignFolder(OwnedFolder):
    MARKER = "campaign.json"
    WHAT = "campaign"


def tasks(cfg: ExperimentConfig) -> list[Task]:
    """Every task of ``[campaign]``: configurations in their order, windows in time."""
    starts = cfg.campaign.window_starts()
    return [Task(c, s) for c in cfg.campaign.configurations for s in starts]


def task_config(cfg: ExperimentConfig, start) -> ExperimentConfig:
    """The run configuration of the window starting at ``start``."""
    return replace(cfg, data=DataSettings(**{**asdict(cfg.data),
                                             "start": start.strftime("%Y-%m-%d %H:%M")}),
                   campaign=CampaignSettings()).with_hours(cfg.campaign.window_hours)


def _task_state(folder: RunFolder, cfg: ExperimentConfig, configuration: str) -> str:
    """``new``, ``complete`` (the same request: reused), ``outputs`` (complete, its
    tables intact, metrics.json missing: written again from them) or
    ``incomplete`` (resumed); RunFolderError if the folder holds a run for another
    request, is not ours, or is complete with tables changed since."""
    folder.check_ours()
    st = folder.status()
    if st is None:
        return "new"
    diff, old = differences(folder, st, cfg, configuration)
    if old.run.hours != cfg.run.hours:
        diff.append(f"[run] hours (run: {old.run.hours!r}, requested: {cfg.run.hours!r})")
    if diff:
        raise RunFolderError(f"{folder.path} holds a run for another request: "
                             f"{'; '.join(diff[:3])}{' ...' if len(diff) > 3 else ''}; "
                             "it is never overwritten: use another --out")
    if st.get("status") != "complete":
        return "incomplete"
    try:  # what validate and plot will read: the tables exactly as the run left them
        folder.verify_complete(int(st.get("steps", 0)))
    except RunFolderError as exc:
        raise RunFolderError(f"{exc}; move {folder.path} away and --resume runs the task "
                             "again") from None
    return "complete" if (folder.path / "metrics.json").is_file() else "outputs"


# -- the task, as a worker runs it ------------------------------------------------------
def run_task(config_toml: str, configuration: str, folder: str,
             data_sha256: dict[str, str] | None = None) -> dict:
    """Run (or resume, or reuse) one task's run folder; never raises for a run that
    fails: returns ``{"status": "complete", "metrics": {...}}`` or
    ``{"status": "failed", "error": "..."}``. Executed on a Dask worker.
    ``data_sha256``: the data files' digests the campaign started with; a task
    whose files differ, before its run or in what its run read, fails naming
    the file, so a campaign never mixes two versions of a file."""
    matplotlib.use("Agg")
    try:
        cfg = ExperimentConfig.from_dict(tomllib.loads(config_toml))
        if data_sha256 is not None:
            check_data_unchanged(data_sha256, cfg.data.digests(), cfg)
        f = RunFolder(folder)
        state = _task_state(f, cfg, configuration)
        if state == "incomplete":
            try:
                f.verify_checkpoint()
            except RunFolderError:  # an unusable checkpoint: start over (never a complete run)
                loop.run(cfg, configuration, folder, restart=True, finish=write_metrics)
            else:
                loop.run(cfg, configuration, folder, resume=True, finish=write_metrics)
        elif state == "new":
            loop.run(cfg, configuration, folder, finish=write_metrics)
        elif state == "outputs":  # the tables are whole: their metrics again
            write_metrics(f, cfg)
        if data_sha256 is not None:  # what the run itself read
            read = ((f.status() or {}).get("request") or {}).get("data_sha256") or {}
            check_data_unchanged(data_sha256, read, cfg)
        metrics = json.loads((Path(folder) / "metrics.json").read_text())
        return {"status": "complete", "metrics": metrics, "error": ""}
    except Exception as exc:  # noqa: BLE001 (recorded in windows.csv; the others go on)
        msg = str(exc) if isinstance(exc, USER_ERRORS) else f"{type(exc).__name__}: {exc}"
        return {"status": "failed", "metrics": None, "error": " ".join(msg.split())[:500]}


def check_data_unchanged(started: dict[str, str], now: dict[str, str],
                         cfg: ExperimentConfig) -> None:
    """Refuse data files whose digests differ from those the campaign started with
    (one line naming the first)."""
    why = data_changes(started, now, cfg, "the campaign started")
    if why:
        raise DataError(f"{why[0]}: a campaign never mixes two versions of a file; restore "
                        "it and --resume, or start another campaign")


# -- the campaign, as the client runs it ----------------------------------------------
def stored_config(folder: CampaignFolder, st: dict) -> ExperimentConfig:
    """The configuration a campaign folder's ``campaign.json`` holds (its digest
    checked); RunFolderError if it is missing or damaged."""
    if st:
        folder.check_format(st)
    request = st.get("request") if isinstance(st.get("request"), dict) else {}
    text = request.get("config")
    try:
        if not isinstance(text, str) or sha256_text(text) != request.get("config_sha256"):
            raise ValueError
        return ExperimentConfig.from_stored(text)
    except (ValueError, tomllib.TOMLDecodeError, ConfigError):
        raise RunFolderError(f"{folder.path / 'campaign.json'} does not hold the campaign's "
                             "configuration (missing or changed); use another --out") from None


def _check_request(cfg: ExperimentConfig, folder: CampaignFolder, resume: bool
                   ) -> ExperimentConfig | None:
    """The stored configuration of a campaign to resume (None for a new one);
    refuses what a campaign cannot honour, before anything is written."""
    folder.check_ours()
    st = folder.status()
    folder.check_format(st)
    if st is None:
        if resume:
            raise RunFolderError(f"{folder.path} holds no campaign to resume; start one "
                                 "without --resume")
        return None
    if not resume:
        raise RunFolderError(f"{folder.path} already holds a campaign (status "
                             f"{st.get('status')}); continue or re-check it with --resume, "
                             "or use another --out")
    old = stored_config(folder, st)
    recorded = (st.get("request") or {}).get("data_sha256")
    if isinstance(recorded, dict):
        check_data_unchanged(recorded, old.data.digests(), old)
    diff = config_differences(old, cfg, label="campaign", ignore=(
        *(f"campaign.{k}" for k in MAY_CHANGE), *NOT_USED))
    if diff:
        raise RunFolderError(f"the campaign in {folder.path} differs from this request: "
                             f"{'; '.join(diff[:3])}{' ...' if len(diff) > 3 else ''}. A "
                             "resumed campaign may add or drop windows and configurations "
                             "only: use another --out")
    return old


def campaign(cfg: ExperimentConfig | None, out: str | Path, scheduler: str | None = None,
             workers: int | None = None, resume: bool = False, quiet: bool = False
             ) -> list[Outcome]:
    """Run the campaign of ``cfg`` (default: the stored one when resuming, else the
    default configuration's year) into ``out``; returns one outcome per task."""
    check_workers(workers)
    if scheduler is not None and workers is not None:
        raise RunFolderError("--workers sizes the local cluster; with --scheduler the "
                             "cluster's own workers run the tasks: give one of the two")
    check_scheduler(scheduler)
    folder = CampaignFolder(out)
    folder.check_ours()
    st = folder.status()
    if cfg is None:
        cfg = stored_config(folder, st) if resume and st is not None else ExperimentConfig()
    _check_request(cfg, folder, resume)
    todo = tasks(cfg)
    configs = {s: task_config(cfg, s) for s in cfg.campaign.window_starts()}
    texts = {s: c.to_toml() for s, c in configs.items()}
    # validate everything before the folder is touched: the data cover the first and
    # the last window (with the forecaster's training days before the first), the FMU
    # builds, and every task folder that exists is ours and holds this request
    starts = cfg.campaign.window_starts()
    for s in {starts[0], starts[-1]}:
        loop.prepare(configs[s], todo[0].configuration)
    states = {}
    for t in todo:
        f = RunFolder(folder.path / t.folder)
        states[t] = (_task_state(f, configs[t.start], t.configuration) if f.path.exists()
                     else "new")
    pending = [t for t in todo if states[t] != "complete"]
    t0 = time.perf_counter()
    # signals are recorded from here on: a Ctrl-C or SIGTERM while the cluster starts
    # stops the campaign as soon as it has started, and the cluster is closed
    with stop_on_signals() as stop:
        client, cluster = connect(scheduler, workers) if pending else (None, None)
        try:
            stop.check()
            with folder.locked():
                folder.may_write(*CAMPAIGN_FILES)
                started = (((st or {}).get("request") or {}).get("data_sha256")
                           or cfg.data.digests())
                folder.set_status(status="running", error=None, files=list(CAMPAIGN_FILES),
                                  request={"config": cfg.to_toml(),
                                           "config_sha256": sha256_text(cfg.to_toml()),
                                           "data_sha256": started},
                                  tasks=len(todo))
                outcomes: dict[Task, dict] = {}
                for t in todo:  # complete for the same request: read, never recomputed
                    if states[t] == "complete":
                        m = json.loads((folder.path / t.folder / "metrics.json").read_text())
                        outcomes[t] = {"status": "complete", "metrics": m, "error": ""}
                try:
                    if pending:
                        _execute(client, pending, texts, folder.path, outcomes, quiet,
                                 len(todo), t0, stop, started)
                except BaseException as exc:
                    status = "interrupted" if not isinstance(exc, Exception) else "failed"
                    with contextlib.suppress(OSError):
                        folder.set_status(status=status, error=f"{type(exc).__name__}: {exc}")
                    raise
                result = [Outcome(t, outcomes[t]) for t in todo]
                failed = sum(o.result["status"] != "complete" for o in result)
                try:
                    write_outputs(result, cfg, folder.path)
                    folder.set_status(
                        status="complete" if not failed else "complete_with_failures",
                        error=None, failed=failed,
                        wall_time_s=round(time.perf_counter() - t0, 1))
                except OSError as exc:  # a full disk: the runs are kept, --resume ends it
                    what = io_message(exc, f"cannot write the campaign's outputs in "
                                           f"{folder.path}")
                    with contextlib.suppress(OSError):
                        folder.set_status(status="failed", error=what)
                    raise RunFolderError(f"{what}; every finished run is kept") from None
        except OSError as exc:  # the campaign's own files (the runs record theirs)
            raise RunFolderError(io_message(exc, f"cannot write the campaign folder "
                                                 f"{folder.path}")) from None
        finally:
            close(client, cluster)
    return result


# how long the client may be without its scheduler before the campaign stops (a
# scheduler that is restarted within it is reconnected to by Dask itself)
SCHEDULER_GRACE_S = 20.0


def _finished(root: Path, t: Task, text: str) -> dict | None:
    """The outcome of a task whose folder holds its complete run, whatever its future
    says (a scheduler that died after the run ended cancels a finished task)."""
    with contextlib.suppress(Exception):
        cfg = ExperimentConfig.from_dict(tomllib.loads(text))
        f = RunFolder(root / t.folder)
        if _task_state(f, cfg, t.configuration) == "complete":
            return {"status": "complete", "error": "",
                    "metrics": json.loads((f.path / "metrics.json").read_text())}
    return None


def _execute(client, pending: list[Task], texts: dict, root: Path, outcomes: dict,
             quiet: bool, total: int, t0: float, stop, started: dict[str, str]) -> None:
    from distributed import CancelledError

    futures = {}
    lost_since = None

    def lost() -> RunFolderError:
        """The campaign's end when the scheduler is gone: what finished is recorded."""
        for t in futures.values():
            done = _finished(root, t, texts[t.start])
            if done is not None:
                outcomes[t] = done
        return RunFolderError(
            f"lost the Dask scheduler (the client is {client.status}); every finished run "
            "is kept: start a scheduler and continue with --resume")

    try:
        for t in pending:
            key = f"droopmpc-{t.configuration}-{t.stamp}-{sha256_text(texts[t.start])[:12]}"
            futures[client.submit(run_task, texts[t.start], t.configuration,
                                  str(root / t.folder), started, key=key, pure=False)] = t
        done_before = total - len(pending)
        t_run = time.perf_counter()
        n_done, shown = 0, (-1, 0.0)
        while futures:
            stop.check()
            finished = [f for f in futures if f.done()]
            for f in finished:
                t = futures.pop(f)
                try:
                    outcomes[t] = f.result()
                except CancelledError:
                    done = _finished(root, t, texts[t.start])
                    if done is None and client.status != "running":
                        futures[f] = t  # not the task's failure: the scheduler is gone
                        raise lost() from None
                    outcomes[t] = done or {
                        "status": "failed", "metrics": None,
                        "error": "cancelled (the scheduler dropped the task)"}
                except Exception as exc:  # noqa: BLE001 (KilledWorker and the like)
                    outcomes[t] = _finished(root, t, texts[t.start]) or {
                        "status": "failed", "metrics": None,
                        "error": " ".join(f"{type(exc).__name__}: {exc}".split())[:500]}
                n_done += 1
            if client.status == "running":
                lost_since = None
            elif lost_since is None:
                lost_since = time.perf_counter()
            elif time.perf_counter() - lost_since > SCHEDULER_GRACE_S:
                raise lost()
            now = time.perf_counter()
            if not quiet and (n_done != shown[0] or now - shown[1] > 10.0):
                _progress(done_before + n_done, total, n_done, len(futures), now - t_run,
                          outcomes, t0)
                shown = (n_done, now)
            if futures and not finished:
                time.sleep(0.25)
        if not quiet:
            print(file=sys.stderr)
    except BaseException:
        for f in list(futures):
            with contextlib.suppress(Exception):
                f.cancel()
        raise


def _progress(done: int, total: int, n_done: int, left: int, elapsed: float,
              outcomes: dict, t0: float) -> None:
    failed = sum(r["status"] != "complete" for r in outcomes.values())
    eta = f"{elapsed / n_done * left / 60:5.1f} min" if n_done else "   --   "
    print(f"\rcampaign: {done}/{total} tasks done, {failed} failed, ETA {eta}, "
          f"elapsed {(time.perf_counter() - t0) / 60:5.1f} min   ", end="", file=sys.stderr,
          flush=True)


def write_outputs(outcomes: list[Outcome], cfg: ExperimentConfig, root: Path) -> None:
    """windows.csv (only if its bytes change), summary.md, campaign.png and
    reliability.png and box.png."""
    text = windows_csv(outcomes)
    f = root / "windows.csv"
    if not f.is_file() or f.read_text() != text:
        atomic_write(f, text.encode())
    atomic_write(root / "summary.md", summary_markdown(outcomes, cfg).encode())
    plot_campaign(outcomes, cfg, root / "campaign.png")
    plot_reliability(outcomes, cfg, root / "reliability.png")
    plot_box(outcomes, cfg, root / "box.png")


def replot(folder: CampaignFolder) -> list[Path]:
    """Redraw ``campaign.png``, ``reliability.png`` and ``box.png`` from the task folders
    (``droopmpc plot DIR``)."""
    cfg = stored_config(folder, folder.status() or {})
    folder.may_write("campaign.png", "reliability.png", "box.png")
    outcomes = []
    for t in tasks(cfg):
        f = folder.path / t.folder / "metrics.json"
        run_st = RunFolder(folder.path / t.folder).status() if f.is_file() else None
        ok = run_st is not None and run_st.get("status") == "complete"
        outcomes.append(Outcome(t, {"status": "complete" if ok else "missing",
                                    "metrics": json.loads(f.read_text()) if ok else None}))
    made = (plot_campaign(outcomes, cfg, folder.path / "campaign.png")
            + plot_reliability(outcomes, cfg, folder.path / "reliability.png")
            + plot_box(outcomes, cfg, folder.path / "box.png"))
    folder.wrote("box.png")   # a campaign made before it had this figure claims it now
    return made


__all__ = ["CampaignFolder", "campaign", "replot", "run_task", "stored_config", "task_config",
           "tasks"]
