"""Delays and losses on the bench link: the closed loop's energy and reliability
against the delay of every answer and the share of requests lost.

Each case is a virtual lab (:mod:`cosim.bench.lab`, free-running: it never waits
for the controller after its start) and a served controller
(:mod:`cosim.bench.serve`) in two processes on 127.0.0.1, over Modbus TCP with the
paper's integer map, on an accelerated clock of ``speed`` plant seconds per wall
second. Every time of the link is scaled with the clock, so a case is what a
real-time bench of that link would see: an answer delay of d s is d / speed wall
seconds in the lab, the request timeout 1 s, the poll of the plant's clock 1 s,
the deadline a quarter of the interval. All cases run at once (the processes
mostly wait), each for ``hours`` from the configuration's start.

Per case, from the lab's own plant table (every communication point) and the
served run's record: PV and FC energy, shed energy, limit-violation samples,
seconds outside the frequency band, the largest |mu|; the steps that fell back
(the plan's next step or the safe state), the intervals missed, the deadlines
missed; all against the case with neither delay nor loss.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import socket
import time
from dataclasses import replace
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from plant.bench import Bench, BenchError

from ..analyses.box import durations
from ..analyses.metrics import limit_violations
from ..analyses.plots import STYLE, save
from ..bench.lab import Lab
from ..bench.serve import serve
from ..config import ExperimentConfig
from ..engine.folders import new_output_folder, save_results
from ..errors import RunFolderError

DELAYS = (0.0, 1.0, 2.0, 4.0)      # s per answer, as a real-time bench would see it
LOSSES = (0.0, 0.05, 0.1, 0.2)     # share of requests never answered
SPEED = 180.0                      # one 30-min interval per 10 wall seconds
HOURS = 12.0
TIMEOUT_S = 10.0                   # a request's timeout, s on the real-time bench
GRACE_S = 30.0                     # wall s a served run may take after its lab ends


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _bench(cfg: ExperimentConfig, path: str, port: int, speed: float) -> Bench:
    b = Bench.load(path, cfg.topology, port=port, protocol="modbus")
    # a real-time bench's times, scaled with the clock: a request waits 10 s (above
    # every delay studied: a later answer is a lost one), the clock is read every 1 s,
    # a measurement is stale after 60 s
    return replace(b, link=replace(b.link, timeout_s=max(TIMEOUT_S / speed, 0.001)),
                   serve=replace(b.serve, speed=speed, poll_s=max(1.0 / speed, 1e-4),
                                 max_age_s=60.0 / speed))


def _lab(cfg_toml: str, bench: str, port: int, speed: float, faults: str, out: str) -> None:
    cfg = ExperimentConfig.from_stored(cfg_toml)
    Lab(cfg, _bench(cfg, bench, port, speed), speed=speed, hold=0.0, faults=faults, out=out,
        quiet=True, start_wait=120.0).run()


def _serve(cfg_toml: str, bench: str, configuration: str, port: int, speed: float,
           out: str) -> None:
    cfg = ExperimentConfig.from_stored(cfg_toml)
    serve(cfg, configuration, _bench(cfg, bench, port, speed), out, quiet=True)


def _faults(delay: float, loss: float, speed: float) -> str:
    text = "seed = 1\n"
    if delay > 0:
        text += f'[[fault]]\nkind = "delay"\nvalue = {delay / speed!r}\n'
    if loss > 0:
        text += f'[[fault]]\nkind = "drop"\nvalue = {loss!r}\n'
    return text


def latencies(plant: pd.DataFrame, writes: Path, interval_s: float,
              signal: str = "u_B") -> np.ndarray:
    """Per step whose ``signal`` changed, the plant seconds from its boundary until
    the plant held the new value (what the plant read back, so the register's
    rounding is the plant's own): when the setpoints landed."""
    if not writes.is_file():
        return np.array([])
    w = pd.read_csv(writes)
    w = w[(w["name"] == signal) & (w["verdict"] == "ok")]
    out = []
    prev = None
    for k, value in zip(w["k"], w["read_back"], strict=True):
        rows = plant[plant["k"] == k]
        if prev is not None and value != prev and len(rows):
            hit = rows["t"][np.isclose(rows[signal], value, rtol=0, atol=1e-12)]
            if len(hit):
                out.append(float(hit.iloc[0]) - k * interval_s)
        prev = value
    return np.array(out)


def case_metrics(case: Path, cfg: ExperimentConfig) -> dict:
    """One case's energies and reliability, from its lab's plant table and its
    served run's steps, events and metrics."""
    plant = pd.read_csv(case / "lab" / "plant.csv.gz")
    f = case / "served" / "steps.csv"
    steps = pd.read_csv(f) if f.is_file() else pd.DataFrame({"path": []})
    events = pd.read_csv(case / "served" / "events.csv") if (
        case / "served" / "events.csv").is_file() else pd.DataFrame({"kind": []})
    mg, last = cfg.microgrid, plant.iloc[-1]
    dt = durations(plant)
    mu = plant["mu"].to_numpy()
    band = (mu < mg.mu_min - 1e-9) | (mu > mg.mu_max + 1e-9)
    viol = limit_violations(plant, cfg)
    fcs = [u.name for u in cfg.topology.switched]
    kinds = events["kind"].value_counts().to_dict()
    mf = case / "served" / "metrics.json"
    served = json.loads(mf.read_text()) if mf.is_file() else {}
    counts = served.get("faults", {})
    lat = latencies(plant, case / "served" / "writes.csv", mg.interval_s)
    return {"latency_median_s": float(np.median(lat)) if len(lat) else float("nan"),
            "latency_max_s": float(np.max(lat)) if len(lat) else float("nan"),
            "pv_puh": float(last["E_PV"]), "fc_puh": float(sum(last[f"E_{f}"] for f in fcs)),
            "shed_puh": float(last["E_shed"]),
            "limit_violations": int(sum(v["count"] for v in viol.values())),
            "band_s": float(np.sum(dt[band])), "mu_max": float(np.max(np.abs(mu))),
            "steps": int(len(steps)),
            "fallback_steps": int(steps["path"].isin(["shifted", "heuristic"]).sum()),
            "missed": int(kinds.get("missed", 0)), "deadline": int(kinds.get("deadline", 0)),
            "missing": int(kinds.get("missing", 0)), "write_lost": int(kinds.get("write_lost", 0)),
            "requests": int(served.get("requests", 0)),
            "requests_lost": int(counts.get("requests_lost", 0)),
            "complete": mf.is_file()}


def link_study(out: Path, bench: Path, cfg: ExperimentConfig | None = None,
               configuration: str = "adaptive", quick: bool = False, speed: float = SPEED
               ) -> str:
    """Run every (delay, loss) case over the Modbus map of the bench file ``bench``
    into the new or empty folder ``out``; the table."""
    cfg = (cfg or ExperimentConfig()).with_hours(2.0 if quick else HOURS)
    # refused in one line before any folder: a bad file, or one whose map lacks the
    # step counter the cases' labs wait for at their start
    if not _bench(cfg, str(bench), 5020, speed).map.has("step"):
        raise BenchError(f"--bench {bench}: the link study's labs start with their "
                         "controllers' first step, and the map has no signal 'step'")
    out = new_output_folder(out, "link study")
    delays, losses = ((0.0, 2.0), (0.0, 0.2)) if quick else (DELAYS, LOSSES)
    cases = [(d, loss) for d in delays for loss in losses]
    ctx = mp.get_context("spawn")   # fresh interpreters: no state shared with this one
    procs = []
    text = cfg.to_toml()
    labs = []
    for d, loss in cases:   # every lab first: their start-ups overlap
        folder = out / "cases" / f"delay{d:g}_loss{loss:g}"
        folder.mkdir(parents=True)
        (folder / "faults.toml").write_text(_faults(d, loss, speed))
        port = _free_port()
        lab = ctx.Process(target=_lab, args=(text, str(bench), port, speed,
                                             str(folder / "faults.toml"), str(folder / "lab")))
        lab.start()
        labs.append((folder, port, lab))
    for folder, port, lab in labs:
        _listening(port, lab)
        srv = ctx.Process(target=_serve, args=(text, str(bench), configuration, port, speed,
                                               str(folder / "served")))
        srv.start()
        procs.append((folder, lab, srv))
    for folder, lab, srv in procs:
        lab.join()
        srv.join(GRACE_S)
        if srv.is_alive():   # its plant is gone: a served run would wait for it forever
            srv.terminate()
            srv.join()
        if lab.exitcode != 0:
            raise RunFolderError(f"the link study's lab of case {folder.name} failed (exit "
                                 f"{lab.exitcode}); its folders are in {folder}")
    rows = [{"delay_s": d, "loss": loss, **case_metrics(f, cfg)}
            for (d, loss), (f, _, _) in zip(cases, procs, strict=True)]
    result = {"speed": speed, "hours": cfg.run.hours, "configuration": configuration,
              "protocol": "modbus", "cases": rows}
    save_results(out, "links.json", json.dumps(result, indent=1).encode())
    table_text = table(rows, cfg.run.hours, speed)
    save_results(out, "links.md", table_text.encode())
    plot(rows, out)
    return table_text + f"\nresults in {out} (links.json, links.md, links.png, cases/)"


def _listening(port: int, proc, timeout: float = 120.0) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        if not proc.is_alive():
            raise RunFolderError(f"a virtual lab of the link study ended at start "
                                 f"(exit {proc.exitcode})")
        time.sleep(0.05)
    raise RunFolderError(f"a virtual lab of the link study did not listen on {port}")


def table(rows: list[dict], hours: float, speed: float) -> str:
    base = next(r for r in rows if r["delay_s"] == 0 and r["loss"] == 0)
    head = (f"# Delays and losses on the bench link\n\n{hours:g} h of the adaptive MPC over "
            f"Modbus TCP, each answer delayed and a share of requests lost (times as a "
            f"real-time bench sees them; run at {speed:g}x). Differences are against the "
            "case with neither.\n\n"
            "The setpoints land (median / largest, plant seconds after the boundary) "
            "when the plant first holds a step's new battery setpoint.\n\n"
            "| delay (s) | loss | setpoints land (s) | PV (pu h) | FC (pu h) | shed (pu h) | "
            "limit viol. | band (s) | max abs mu (rad/s) | fell back | missed | deadline | "
            "requests lost |\n"
            "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n")
    lines = []
    for r in rows:
        def d(key, fmt=".4f", r=r):
            v = r[key] - base[key]
            return f"{r[key]:{fmt}}" + ("" if r is base else f" ({v:+{fmt}})")
        lines.append(f"| {r['delay_s']:g} | {100 * r['loss']:.0f} % | "
                     f"{r['latency_median_s']:.0f} / {r['latency_max_s']:.0f} | {d('pv_puh')} | "
                     f"{d('fc_puh')} | {d('shed_puh')} | {r['limit_violations']} | "
                     f"{r['band_s']:.0f} | {r['mu_max']:.3f} | {r['fallback_steps']} of "
                     f"{r['steps']} | {r['missed']} | {r['deadline']} | "
                     f"{r['requests_lost']} of {r['requests']} |")
    return head + "\n".join(lines) + "\n"


def plot(rows: list[dict], out: Path) -> None:
    df = pd.DataFrame(rows)
    base = df[(df.delay_s == 0) & (df.loss == 0)].iloc[0]
    with plt.rc_context(STYLE):
        fig, ax = plt.subplots(1, 2, figsize=(9, 3.4))
        for loss, g in df.groupby("loss"):
            g = g.sort_values("delay_s")
            label = f"{100 * loss:.0f} % lost"
            line, = ax[0].plot(g.delay_s, g.latency_median_s, "o-", label=label)
            ax[0].plot(g.delay_s, g.latency_max_s, "o:", color=line.get_color())
            ax[1].plot(g.delay_s, 1e3 * (g.pv_puh - base.pv_puh), "o-", label=label)
        ax[0].set(xlabel="delay per answer (s)",
                  ylabel="setpoints land after the boundary (s)\nmedian (solid), largest (dotted)")
        ax[1].set(xlabel="delay per answer (s)", ylabel="PV energy - no-fault case (mpu h)")
        ax[0].legend(frameon=False)
        fig.tight_layout()
        save(fig, out / "links")
