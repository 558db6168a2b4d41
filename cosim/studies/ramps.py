"""How long should an update's ramp be? ``T_ramp`` against the gains and X.

The disturbance is an MPC update at its worst. From the synchronized steady
state (8)-(9) with no PV (mu = 0) an update moves the FC down to p_F_min, the
battery takes the difference, and the gains swap, (chi_F, chi_B) = (a, b) ->
(b, a), for every pair from the paper's range [0.314, 3.141]. Two moves
(``MOVES``): ``1pu``, the year's worst update (u_F 1.2 -> 0.2, u_B -0.2 -> 0.8,
1 pu of load), and ``full``, the largest the MPC can command (u_F p_F_max = 2.0
-> 0.2, u_B p_B_min = -1.0 -> 0.8). Before and after, the steady state has
mu = 0 and the FC at or above its minimum, so any time outside the frequency
band or below p_F_min is the transient.

Per case (the FMU, plant parameter ``T_ramp``):

- ``mu_peak``: max |mu - mu_ss| with mu_ss = 0 of the new inputs (the MPC's view);
- ``mu_sync_peak``: max |mu - mu_sync|, mu_sync the synchronized motion along the
  ramped references (``u_ref_F`` ...; how far the ramp itself is from quasi-static);
- ``fc_undershoot``: max(p_F_min - p_F, 0), pu;
- ``lead``: p_F - u_ref_F halfway through the ramp, pu, against ``lead_closed_form``
  (:func:`lead_closed_form`);
- ``settling``: the time after the update until p_F stays within 1 % of the
  move of its steady state, s;
- ``missed_energy``: the FC energy of the interval (30 min) minus what the MPC's
  steady state assumes from the update on, pu h (the ramp delivers the move late).

Why no ramp keeps the FC at or above p_F_min when it ends there: along a ramp of
rate r = du_F/dt the droop (7a) compares the *filtered* power (7b), which lags
the power by tau_F r, with the reference, so the power leads its reference by
the closed form of :func:`lead_closed_form`, about tau_F |r|. The FC therefore
arrives at p_F_min that much early and dips below it by about tau_F |du_F| /
T_ramp before it settles, for any finite ramp. ``choose`` applies docs/results/ramps.md's
reading of the rule for the default ("Our readings of the paper"): the shortest
ramp with |mu| <= the band and the FC's power above 0 (it never reverses) for
every gain pair and both moves at X = 0.1 pu.
"""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from controller import MicrogridParameters
from microgrid import paper
from plant import FMUPlant, PlantError, steady_state

from ..analyses.plots import STYLE, save
from ..engine.cluster import check_workers
from ..engine.folders import new_output_folder, save_results
from .sensitivity import sweep as sweep_cases

PAPER = MicrogridParameters()  # Table II: the band, the gain range, dT
F, B = paper().units           # the paper's FC and battery
T_RAMP = (0.0, 1.0, 2.0, 3.0, 5.0, 10.0, 20.0, 30.0, 60.0, 120.0)
GAINS = (PAPER.chi_min, 1.0, PAPER.chi_max)
X = (0.05, 0.1, 0.2)
MOVES = {  # name: (inputs before, setpoints after)
    "1pu": (dict(u_F=1.2, u_B=-0.2, w_L=1.0), dict(u_F=0.2, u_B=0.8)),
    "full": (dict(u_F=2.0, u_B=-1.0, w_L=1.0), dict(u_F=0.2, u_B=0.8)),
}
COMMON = dict(u_PV=0.0, w_PV=0.0, delta_F=True)
INTERVAL = PAPER.interval_s  # s, the MPC interval over which the energy is counted
MU_MAX = PAPER.mu_max        # rad/s, Table II's band
P_F_MIN = F.p_min            # pu
TAU = F.tau                  # s, tau_F = tau_B, the plant's default (7b)


def lead_closed_form(rate: float, chi_sum: float, p_F: float, p_B: float, X_: float,
                     tau: float = TAU, V: float = 1.0) -> float:
    """How far the FC's power runs ahead of a reference ramping at ``rate`` (pu/s)
    while the battery's ramps at -rate, the load fixed: the ramp's steady motion of
    (7a)-(7b) linearised. With e = p_F - u_F, the filtered powers lag the powers by
    tau * rate, and the angle difference phi = theta_F - theta_B must change at
    rate / K, K = K_F K_B / (K_F + K_B) the synchronising coefficient of the two
    lines to the PCC (K_i = V_i V_0 cos(theta_i - theta_0) / X_i); so
    rate / K = -(chi_F + chi_B) (e - tau rate), e = rate (tau - 1 / (K chi_sum))."""
    k_F = V * V / X_ * np.sqrt(1.0 - (p_F * X_ / V**2) ** 2)
    k_B = V * V / X_ * np.sqrt(1.0 - (p_B * X_ / V**2) ** 2)
    K = k_F * k_B / (k_F + k_B)
    return rate * (tau - 1.0 / (K * chi_sum))


def grid(T: float) -> np.ndarray:
    """Communication points: 0.02 s through the ramp and 30 s after it, then 10 s."""
    fine_end = T + 30.0
    fine = np.arange(int(round(fine_end / 0.02)) + 1) * 0.02
    coarse = np.arange(np.ceil(fine_end / 10.0) * 10.0, INTERVAL + 1e-9, 10.0)
    return np.unique(np.round(np.concatenate([fine, coarse]), 9))


def update(T: float, a: float, b: float, X_: float, move: str, t: np.ndarray,
           names: tuple[str, ...], fmu_path: Path | None = None
           ) -> tuple[dict, dict, np.ndarray]:
    """The inputs before and after the update (``move``, the gains (a, b) swapped)
    and the FMU's ``names`` at the communication points ``t`` after it."""

    start, to = MOVES[move]
    before = dict(COMMON, **start, chi_F=a, chi_B=b)
    after = dict(before, **to, chi_F=b, chi_B=a)
    params = dict(T_ramp=T, X_F=X_, X_B=X_, x_0_B=1.5, p_min_F=P_F_MIN)
    with FMUPlant(fmu_path, parameters=params, inputs=before) as p:
        p.set(**{k: after[k] for k in ("u_F", "u_B", "chi_F", "chi_B")})
        rows, _ = p.sweep(t, {}, names)
    return before, after, rows


def case(T: float, a: float, b: float, X_: float, move: str = "1pu",
         fmu_path: Path | None = None) -> dict:
    """One update through the FMU; see the module docstring for what is measured."""

    out = dict(T_ramp=T, chi_from=(a, b), X=X_, move=move, lost_sync=False)
    t = grid(T)
    names = ("p_F", "mu", "u_ref_F", "u_ref_B", "chi_ref_F", "chi_ref_B")
    try:
        before, after, rows = update(T, a, b, X_, move, t, names, fmu_path)
    except PlantError as exc:
        out.update(lost_sync=True, message=str(exc).splitlines()[-1][:200])
        return out
    ss = steady_state(**after)
    r = dict(zip(names, rows.T, strict=True))
    sync = steady_state(u_F=r["u_ref_F"], u_B=r["u_ref_B"], u_PV=before["u_PV"],
                        chi_F=r["chi_ref_F"], chi_B=r["chi_ref_B"], w_PV=before["w_PV"],
                        w_L=before["w_L"])
    tt = t[1:]
    dt = np.diff(t)
    du = after["u_F"] - before["u_F"]
    off = np.abs(r["p_F"] - ss.p_F) > 0.01 * abs(du)
    out.update(
        mu_peak=float(np.max(np.abs(r["mu"] - ss.mu))),
        mu_sync_peak=float(np.max(np.abs(r["mu"] - sync.mu))),
        fc_undershoot=float(max(np.max(P_F_MIN - r["p_F"]), 0.0)),
        settling=float(tt[np.nonzero(off)[0][-1]]) if off.any() else 0.0,
        # the held sample over each step (the master's convention)
        missed_energy=float(np.sum((r["p_F"] - ss.p_F) * dt) / 3600.0),
    )
    if T > 0:  # halfway through the ramp, where its motion is steady
        i = int(np.argmin(np.abs(tt - T / 2)))
        u_mid = before["u_F"] + du * tt[i] / T
        out.update(lead=float(r["p_F"][i] - r["u_ref_F"][i]),
                   lead_closed_form=float(lead_closed_form(
                       du / T, a + b, u_mid, before["w_L"] - u_mid, X_)))
    return out


def sweep(cases: list[tuple], workers: int | None = None, fmu_path: Path | None = None
          ) -> list[dict]:
    """:func:`case` for every (T_ramp, a, b, X, move) of ``cases``, on the parallel runner."""

    return sweep_cases(cases, workers, fmu_path, case=case)


def choose(results: list[dict], X_: float = 0.1) -> float | None:
    """The shortest T_ramp whose every gain pair and move at X keeps |mu| <= MU_MAX
    and the FC's power above 0, i.e. its undershoot below p_F_min smaller than
    p_F_min (None if no swept ramp does). Why not "at or above p_F_min": see the
    module docstring; the undershoot is reported in full."""
    for T in sorted({r["T_ramp"] for r in results}):
        rows = [r for r in results if r["T_ramp"] == T and r["X"] == X_]
        if rows and all(not r["lost_sync"] and r["mu_peak"] <= MU_MAX
                        and r["fc_undershoot"] < P_F_MIN for r in rows):
            return T
    return None


def table(results: list[dict]) -> str:
    """Markdown: per move, X and T_ramp, the worst case over the gain pairs."""
    lines = ["| move | X (pu) | T_ramp (s) | max mu_peak (rad/s) | max mu_sync_peak (rad/s) "
             "| max FC undershoot (pu) | tau_F du_F / T_ramp (pu) | max lead error of the "
             "closed form | max settling (s) | missed FC energy, mean abs (pu h) "
             "| lost sync |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for move in [m for m in MOVES if any(r["move"] == m for r in results)]:
        du = abs(MOVES[move][1]["u_F"] - MOVES[move][0]["u_F"])
        for X_ in sorted({r["X"] for r in results}):
            for T in sorted({r["T_ramp"] for r in results}):
                rows = [r for r in results
                        if r["move"] == move and r["X"] == X_ and r["T_ramp"] == T]
                ok = [r for r in rows if not r["lost_sync"]]
                if not rows:
                    continue
                if not ok:
                    lines.append(f"| {move} | {X_:g} | {T:g} | – | – | – | – | – | – | – "
                                 f"| {len(rows)} |")
                    continue
                bound = f"{TAU * du / T:.3f}" if T > 0 else "–"
                lead = (f"{max(abs(r['lead'] - r['lead_closed_form']) for r in ok):.4f}"
                        if T > 0 else "–")
                lines.append(
                    f"| {move} | {X_:g} | {T:g} | {max(r['mu_peak'] for r in ok):.3f} | "
                    f"{max(r['mu_sync_peak'] for r in ok):.3f} | "
                    f"{max(r['fc_undershoot'] for r in ok):.3f} | {bound} | {lead} | "
                    f"{max(r['settling'] for r in ok):.1f} | "
                    f"{np.mean([abs(r['missed_energy']) for r in ok]):.4f} | "
                    f"{len(rows) - len(ok)} |")
    T = choose(results)
    lines += ["", f"Band ±{MU_MAX} rad/s, p_F_min = {P_F_MIN} pu, tau_F = {TAU} s. Shortest "
              "ramp that keeps every gain pair and move at X = 0.1 pu inside the band with "
              "the FC's power above 0: "
              + (f"**T_ramp = {T:g} s**." if T is not None else "none of those swept.")]
    return "\n".join(lines) + "\n"


def plot(results: list[dict], out: Path) -> list[Path]:

    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(1, 3, figsize=(7.0, 2.4))
        Ts = sorted({r["T_ramp"] for r in results})
        for j, X_ in enumerate(sorted({r["X"] for r in results})):
            for move, ls in (("1pu", "-"), ("full", "--")):
                for ax, key in zip(axes, ("mu_peak", "fc_undershoot", "missed_energy"),
                                   strict=True):
                    worst = []
                    for T in Ts:
                        v = [abs(r[key]) for r in results if r["X"] == X_ and r["T_ramp"] == T
                             and r["move"] == move and not r["lost_sync"]]
                        worst.append(max(v) if v else np.nan)
                    if not np.all(np.isnan(worst)):
                        ax.plot(Ts, worst, ls=ls, color=f"C{j}", marker="o", ms=2,
                                label=f"X = {X_:g} pu, {move}")
        axes[0].axhline(MU_MAX, color="k", ls=":", lw=0.5)
        axes[1].axhline(P_F_MIN, color="k", ls=":", lw=0.5)
        for ax, lab in zip(axes, (r"worst $|\mu - \mu_{ss}|$ (rad/s)",
                                  r"worst FC undershoot (pu)",
                                  r"worst missed FC energy (pu h)"), strict=True):
            ax.set_xlabel(r"$T_{ramp}$ (s)")
            ax.set_ylabel(lab)
        for ax in axes:
            ax.set_xscale("symlog", linthresh=1.0)  # the step (0) and 1-120 s
            ax.set_xlim(0.0, 1.3 * max(r["T_ramp"] for r in results))
        for ax in axes[:2]:
            ax.set_yscale("log")
        axes[0].legend(fontsize=5)
        fig.tight_layout()
    return save(fig, out / "ramps")


def update_figure(out: Path, Ts=(0.0, 5.0, 30.0), gains=(PAPER.chi_min, PAPER.chi_max),
                  X_: float = 0.1, fmu_path: Path | None = None) -> list[Path]:
    """One update, stepped and ramped: mu and p_F over the first minute."""

    a, b = gains
    t = np.arange(0, 60.0 + 1e-9, 0.02)
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(2, 1, figsize=(3.5, 3.4), sharex=True)
        for T in Ts:
            _, _, rows = update(T, a, b, X_, "1pu", t, ("mu", "p_F"), fmu_path)
            label = "stepped" if T == 0 else f"ramped, T_ramp = {T:g} s"
            axes[0].plot(t[1:], rows[:, 0], label=label)
            axes[1].plot(t[1:], rows[:, 1], label=label)
        for lim in (-MU_MAX, MU_MAX):
            axes[0].axhline(lim, color="k", ls=":", lw=0.5)
        axes[1].axhline(P_F_MIN, color="k", ls=":", lw=0.5)
        axes[0].set_ylabel(r"$\mu$ (rad/s)")
        axes[1].set_ylabel(r"$p_F$ (pu)")
        axes[1].set_xlabel("time after the update (s)")
        axes[0].set_title(rf"1 pu from FC to battery, $\chi$ ({a:g}, {b:g}) → ({b:g}, {a:g}), "
                          f"X = {X_:g} pu")
        axes[0].legend(loc="upper right")
        fig.tight_layout(h_pad=0.3)
    return save(fig, out / "ramps_update")


def ramps(out: Path, quick: bool = False, workers: int | None = None,
          fmu_path: Path | None = None) -> str:
    """Run the sweep into the new or empty folder ``out``; returns the table."""

    check_workers(workers)
    out = new_output_folder(out, "ramp sweep")
    Ts = (0.0, 5.0, 30.0) if quick else T_RAMP
    gains = (PAPER.chi_min, PAPER.chi_max) if quick else GAINS
    xs = (0.1,) if quick else X
    cases = [(T, a, b, X_, m) for m in MOVES for X_ in xs for T in Ts for a in gains
             for b in gains]
    results = sweep(cases, workers, fmu_path)
    save_results(out, "ramps.json", json.dumps(results, indent=1, default=float).encode())
    text = table(results)
    save_results(out, "ramps.md", text.encode())
    plot(results, out)
    update_figure(out, fmu_path=fmu_path)
    return text + f"\nresults in {out} (ramps.json, ramps.md, ramps.png, ramps_update.png)"
