"""How long should an update's ramp be? ``T_ramp`` against the gains and X.

The disturbance is an MPC update at its worst, as the year's runs show it: from
the synchronized steady state of (u_F, u_B) = (1.2, -0.2) pu with 1 pu of load
and no PV (mu = 0), the update moves 1 pu from the FC to the battery
(u_F -> p_F_min = 0.2, u_B -> 0.8) and swaps the gains, (chi_F, chi_B) = (a, b)
-> (b, a), for every pair from the paper's range [0.314, 3.141]. Before and
after, the steady state (8)-(9) has mu = 0 and the FC at or above its minimum,
so any time outside the frequency band or below p_F_min is the transient.

Per case (the FMU, plant parameter ``T_ramp``):

- ``mu_peak``: max |mu - mu_ss| with mu_ss = 0 of the new inputs (the MPC's view);
- ``mu_sync_peak``: max |mu - mu_sync|, mu_sync the synchronized motion along the
  ramped references (``u_F_ref`` ...; how far the ramp itself is from quasi-static);
- ``fc_undershoot``: max(p_F_min - p_F, 0), pu;
- ``settling``: the time after the update until p_F stays within 1 % of the
  1-pu move of its steady state, s;
- ``missed_energy``: the FC energy of the interval (30 min) minus what the MPC's
  steady state assumes from the update on, pu h (the ramp delivers the move late).

``choose`` picks the shortest ramp that keeps mu inside the band and the FC above
its minimum for every gain pair at X = 0.1 pu.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

T_RAMP = (0.0, 5.0, 10.0, 20.0, 30.0, 60.0, 120.0)
GAINS = (0.314, 1.0, 3.141)
X = (0.05, 0.1, 0.2)
BEFORE = dict(u_F=1.2, u_B=-0.2, u_PV=0.0, w_PV=0.0, w_L=1.0, delta_F=True)
AFTER = dict(u_F=0.2, u_B=0.8)
INTERVAL = 1800.0  # s, the MPC interval over which the energy is counted
MU_MAX = 0.314     # rad/s, Table II's band
P_F_MIN = 0.2      # pu


def grid(T: float) -> np.ndarray:
    """Communication points: 0.02 s through the ramp and 30 s after it, then 10 s."""
    fine_end = T + 30.0
    fine = np.arange(int(round(fine_end / 0.02)) + 1) * 0.02
    coarse = np.arange(np.ceil(fine_end / 10.0) * 10.0, INTERVAL + 1e-9, 10.0)
    return np.unique(np.round(np.concatenate([fine, coarse]), 9))


def case(T: float, a: float, b: float, X_: float, fmu_path: Path | None = None) -> dict:
    """One update through the FMU; see the module docstring for what is measured."""
    from plant import Plant, PlantError, steady_state

    before = dict(BEFORE, chi_F=a, chi_B=b)
    after = dict(before, **AFTER, chi_F=b, chi_B=a)
    params = dict(T_ramp=T, X_F=X_, X_B=X_, x_0=1.5, p_F_min=P_F_MIN)
    out = dict(T_ramp=T, chi_from=(a, b), X=X_, lost_sync=False)
    ss = steady_state(**after)
    t = grid(T)
    names = ("p_F", "mu", "u_F_ref", "u_B_ref", "chi_F_ref", "chi_B_ref")
    try:
        with Plant(fmu_path, parameters=params, inputs=before) as p:
            p.set(**{k: after[k] for k in ("u_F", "u_B", "chi_F", "chi_B")})
            rows, _ = p.sweep(t, {}, names)
    except PlantError as exc:
        out.update(lost_sync=True, message=str(exc).splitlines()[-1][:200])
        return out
    r = dict(zip(names, rows.T, strict=True))
    sync = steady_state(u_F=r["u_F_ref"], u_B=r["u_B_ref"], u_PV=0.0, chi_F=r["chi_F_ref"],
                        chi_B=r["chi_B_ref"], w_PV=0.0, w_L=BEFORE["w_L"])
    tt = t[1:]
    dt = np.diff(t)
    off = np.abs(r["p_F"] - ss.p_F) > 0.01 * abs(BEFORE["u_F"] - AFTER["u_F"])
    out.update(
        mu_peak=float(np.max(np.abs(r["mu"] - ss.mu))),
        mu_sync_peak=float(np.max(np.abs(r["mu"] - sync.mu))),
        fc_undershoot=float(max(np.max(P_F_MIN - r["p_F"]), 0.0)),
        settling=float(tt[np.nonzero(off)[0][-1]]) if off.any() else 0.0,
        # the held sample over each step (the master's convention)
        missed_energy=float(np.sum((r["p_F"] - ss.p_F) * dt) / 3600.0),
    )
    return out


def sweep(cases: list[tuple], workers: int | None = None, fmu_path: Path | None = None
          ) -> list[dict]:
    """:func:`case` for every (T_ramp, a, b, X) of ``cases``, in a process pool."""
    from .sensitivity import sweep as pool_sweep

    return pool_sweep(cases, workers, fmu_path, case=case)


def choose(results: list[dict], X_: float = 0.1) -> float | None:
    """The shortest T_ramp whose every gain pair at X keeps |mu| <= MU_MAX and the
    FC at or above its minimum (None if no swept ramp does)."""
    for T in sorted({r["T_ramp"] for r in results}):
        rows = [r for r in results if r["T_ramp"] == T and r["X"] == X_]
        if rows and all(not r["lost_sync"] and r["mu_peak"] <= MU_MAX
                        and r["fc_undershoot"] <= 1e-6 for r in rows):
            return T
    return None


def table(results: list[dict]) -> str:
    """Markdown: per X and T_ramp, the worst case over the gain pairs."""
    lines = ["| X (pu) | T_ramp (s) | max mu_peak (rad/s) | max mu_sync_peak (rad/s) | "
             "max FC undershoot (pu) | max settling (s) | missed FC energy, mean abs (pu h) "
             "| lost sync |", "|---|---|---|---|---|---|---|---|"]
    for X_ in sorted({r["X"] for r in results}):
        for T in sorted({r["T_ramp"] for r in results}):
            rows = [r for r in results if r["X"] == X_ and r["T_ramp"] == T]
            ok = [r for r in rows if not r["lost_sync"]]
            if not ok:
                lines.append(f"| {X_:g} | {T:g} | – | – | – | – | – | {len(rows)} |")
                continue
            lines.append(
                f"| {X_:g} | {T:g} | {max(r['mu_peak'] for r in ok):.3f} | "
                f"{max(r['mu_sync_peak'] for r in ok):.3f} | "
                f"{max(r['fc_undershoot'] for r in ok):.3f} | "
                f"{max(r['settling'] for r in ok):.1f} | "
                f"{np.mean([abs(r['missed_energy']) for r in ok]):.4f} | "
                f"{len(rows) - len(ok)} |")
    T = choose(results)
    lines += ["", f"Band ±{MU_MAX} rad/s, p_F_min = {P_F_MIN} pu. Shortest ramp that keeps "
              "every gain pair at X = 0.1 pu inside both: "
              + (f"**T_ramp = {T:g} s**." if T is not None else "none of those swept.")]
    return "\n".join(lines) + "\n"


def plot(results: list[dict], out: Path) -> list[Path]:
    import matplotlib.pyplot as plt

    from .plots import STYLE, save

    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(1, 3, figsize=(7.0, 2.3))
        for X_ in sorted({r["X"] for r in results}):
            Ts = sorted({r["T_ramp"] for r in results})
            for ax, key in zip(axes, ("mu_peak", "fc_undershoot", "missed_energy"),
                               strict=True):
                worst = []
                for T in Ts:
                    v = [abs(r[key]) for r in results if r["X"] == X_ and r["T_ramp"] == T
                         and not r["lost_sync"]]
                    worst.append(max(v) if v else np.nan)
                ax.plot(Ts, worst, marker="o", ms=2, label=f"X = {X_:g} pu")
        axes[0].axhline(MU_MAX, color="k", ls=":", lw=0.5)
        for ax, lab in zip(axes, (r"worst $|\mu - \mu_{ss}|$ (rad/s)",
                                  r"worst FC undershoot (pu)",
                                  r"worst missed FC energy (pu h)"), strict=True):
            ax.set_xlabel(r"$T_{ramp}$ (s)")
            ax.set_ylabel(lab)
        axes[0].legend()
        fig.tight_layout()
    return save(fig, out / "ramps")


def update_figure(out: Path, Ts=(0.0, 5.0, 30.0), gains=(0.314, 3.141), X_: float = 0.1,
                  fmu_path: Path | None = None) -> list[Path]:
    """One update, stepped and ramped: mu and p_F over the first minute."""
    import matplotlib.pyplot as plt

    from plant import Plant

    from .plots import STYLE, save

    a, b = gains
    before = dict(BEFORE, chi_F=a, chi_B=b)
    after = {**AFTER, "chi_F": b, "chi_B": a}
    t = np.arange(0, 60.0 + 1e-9, 0.02)
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(2, 1, figsize=(3.5, 3.4), sharex=True)
        for T in Ts:
            with Plant(fmu_path, parameters=dict(T_ramp=T, X_F=X_, X_B=X_, x_0=1.5,
                                                 p_F_min=P_F_MIN), inputs=before) as p:
                p.set(**after)
                rows, _ = p.sweep(t, {}, ("mu", "p_F"))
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
    from .results import RunFolderError

    out = Path(out)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise RunFolderError(f"--out {out} exists and is not an empty folder; the sweep "
                             "never overwrites results: choose a new --out")
    Ts = (0.0, 30.0) if quick else T_RAMP
    gains = (0.314, 3.141) if quick else GAINS
    xs = (0.1,) if quick else X
    cases = [(T, a, b, X_) for X_ in xs for T in Ts for a in gains for b in gains]
    results = sweep(cases, workers, fmu_path)
    out.mkdir(parents=True, exist_ok=True)
    (out / "ramps.json").write_text(json.dumps(results, indent=1, default=float))
    text = table(results)
    (out / "ramps.md").write_text(text)
    plot(results, out)
    update_figure(out, fmu_path=fmu_path)
    return text + f"\nresults in {out} (ramps.json, ramps.md, ramps.png, ramps_update.png)"
