"""Fig. 3-like plots of a run and of the study, sized for a paper column (3.5 in).

Regions are shaded by the realised PV availability of each MPC interval, as in
the paper's Fig. 3: zero (I, below 0.01 pu), low (II, below a quarter of the PV
rating) and high (III).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from ..config import ExperimentConfig, configurations
from ..engine.folders import RunFolder
from ..engine.schema import RunSchema
from .windows import bootstrap_ci, end_state_valued, paired, runs_of

STYLE = {"font.size": 7, "axes.titlesize": 7, "axes.labelsize": 7, "legend.fontsize": 6,
         "xtick.labelsize": 6, "ytick.labelsize": 6, "lines.linewidth": 0.8,
         "axes.linewidth": 0.5, "legend.frameon": False}
# every figure's resolution, given to savefig itself (save_as): a style's
# "savefig.dpi" would no longer apply once its rc_context had closed, and most
# figures are saved after it. A 3.5-in column figure is about 1600 px wide
DPI = 500
REGION_COLOURS = {"I": "#e8e8e8", "II": "#fff2cc", "III": "#dcefdc"}
COLOURS = {"F": "#1f77b4", "B": "#d62728", "PV": "#ff7f0e", "L": "#555555"}


def regions(steps: pd.DataFrame, p_PV_max: float, dT: float
            ) -> list[tuple[float, float, str]]:
    """(start h, end h, label) of the zero / low / high PV regions."""
    w = steps["w_PV_real"].to_numpy()
    labels = np.where(w < 0.01, "I", np.where(w < 0.25 * p_PV_max, "II", "III"))
    out, start = [], 0
    for i in range(1, len(labels) + 1):
        if i == len(labels) or labels[i] != labels[start]:
            out.append((steps["time_h"].iloc[start], steps["time_h"].iloc[start] + dT *
                        (i - start), labels[start]))
            start = i
    return out


def _shade(ax, regs) -> None:
    for a, b, lab in regs:
        ax.axvspan(a, b, color=REGION_COLOURS[lab], lw=0, zorder=0)


def _stairs(ax, steps, col, dT, **kw):
    t = np.append(steps["time_h"].to_numpy(), steps["time_h"].iloc[-1] + dT)
    ax.stairs(steps[col].to_numpy(), t, baseline=None, **kw)


def _coarse(plant: pd.DataFrame, every_s: float = 60.0) -> pd.DataFrame:
    """Thin the fine series for plotting: one sample per ``every_s`` seconds."""
    keep = np.isclose(np.mod(plant["t"], every_s), 0.0, atol=1e-6)
    return plant[keep]


def unit_colours(topology) -> dict[str, str]:
    """A colour per unit: blues for the switched units (FCs, diesel sets), reds for
    the batteries (the paper's two units keep F blue, B red)."""
    blues = ["#1f77b4", "#17becf", "#393b79", "#6baed6", "#08519c", "#9ecae1"]
    reds = ["#d62728", "#ff9896", "#8c2d04", "#e377c2", "#a50f15", "#fcae91"]
    out = {}
    for i, u in enumerate(topology.switched):
        out[u.name] = blues[i % len(blues)]
    for i, u in enumerate(topology.storage):
        out[u.name] = reds[i % len(reds)]
    return out


def subscript(name: str) -> str:
    return f"_{{{name}}}"


def run_figure(steps: pd.DataFrame, plant: pd.DataFrame, cfg: ExperimentConfig,
               title: str = ""):
    """Fig. 3 of one run: PV and load, one panel per kind of grid-forming unit (its
    units overlaid: power solid, setpoint dashed), the batteries' SoC, the gains,
    mu and the forecast bands."""

    mg = cfg.microgrid
    T = cfg.topology
    schema = RunSchema.of(T)
    colour = unit_colours(T)
    regs = regions(steps, mg.p_PV_max, mg.dT)
    p = _coarse(plant)
    th = p["t"] / 3600
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(7, 1, figsize=(3.5, 8.2), sharex=True,
                                 gridspec_kw={"height_ratios": [1.4, 1.2, 1.2, 1, 1, 1, 1]})
        ax = axes[0]
        _shade(ax, regs)
        ax.plot(th, p["w_PV"].clip(upper=mg.p_PV_max), color=COLOURS["PV"], ls=":", lw=0.6,
                label="$w_{PV}$ avail.")
        ax.plot(th, p["p_PV"], color=COLOURS["PV"], label="$p_{PV}$")
        _stairs(ax, steps, "u_PV", mg.dT, color=COLOURS["PV"], ls="--", lw=0.6, label="$u_{PV}$")
        ax.plot(th, p["w_L"], color=COLOURS["L"], lw=0.6, label="$w_L$")
        ax.set_ylabel("PV, load (pu)")
        ax.legend(ncol=4, loc="upper left")
        # the switched units' panel, named by their kinds ("FC", "FC, Diesel")
        switched = ", ".join(dict.fromkeys(u.label for u in T.switched))
        for ax, units, label in ((axes[1], T.switched, f"{switched} (pu)"),
                                 (axes[2], T.storage, "battery (pu)")):
            _shade(ax, regs)
            for u in units:
                n = u.name
                ax.plot(th, p[f"p_{n}"], color=colour[n], label=f"$p{subscript(n)}$")
                _stairs(ax, steps, f"u_{n}", mg.dT, color=colour[n], ls="--", lw=0.6,
                        label=f"$u{subscript(n)}$")
            ax.set_ylabel(label)
            ax.legend(ncol=4, loc="upper left")
        ax = axes[3]
        _shade(ax, regs)
        for u, col in zip(T.storage, schema.soc, strict=True):
            ax.plot(plant["t"] / 3600, plant[col], color=colour[u.name] if len(T.storage) > 1
                    else "k", label=f"$x{subscript(u.name)}$")
            for lim in (u.x_min, u.x_max):
                ax.axhline(lim, color=colour[u.name] if len(T.storage) > 1 else "k", ls=":",
                           lw=0.5)
        ax.set_ylabel("SoC $x$ (pu h)")
        if len(T.storage) > 1:
            ax.legend(ncol=4, loc="upper left")
        ax = axes[4]
        _shade(ax, regs)
        for u in T.units:
            _stairs(ax, steps, f"chi_{u.name}", mg.dT, color=colour[u.name],
                    label=rf"$\chi{subscript(u.name)}$")
        ax.set_ylabel(r"gain (rad/(s pu))")
        ax.legend(ncol=4, loc="upper left")
        ax = axes[5]
        _shade(ax, regs)
        ax.plot(plant["t"] / 3600, plant["mu"], color="k", lw=0.5)
        for lim in (mg.mu_min, mg.mu_max):
            ax.axhline(lim, color="k", ls=":", lw=0.5)
        ax.set_ylabel(r"$\mu$ (rad/s)")
        ax = axes[6]
        _shade(ax, regs)
        t = np.append(steps["time_h"].to_numpy(), steps["time_h"].iloc[-1] + mg.dT)
        for s, col in (("PV", COLOURS["PV"]), ("L", COLOURS["L"])):
            ax.fill_between(t[:-1], steps[f"w_{s}_low_0"], steps[f"w_{s}_high_0"], step="post",
                            color=col, alpha=0.3, lw=0)
            ax.step(t[:-1], steps[f"w_{s}_real"], where="post", color=col, lw=0.6,
                    label=f"$w_{{{s}}}$ realised, band")
        ax.set_ylabel("forecast (pu)")
        ax.legend(ncol=2, loc="upper left")
        ax.set_xlabel("time (h)")
        ax.set_xlim(0, t[-1])
        if title:
            axes[0].set_title(title)
        fig.align_ylabels(axes)
        fig.tight_layout(h_pad=0.3)
    return fig


def save(fig, base: Path) -> list[Path]:
    """Write ``fig`` as ``base``.png and ``base``.pdf (:func:`save_as`)."""
    return save_as(fig, base.with_suffix(".png"), base.with_suffix(".pdf"))


def save_as(fig, *paths: Path) -> list[Path]:
    """Write ``fig`` to each path, in the format of its suffix, at :data:`DPI`, and
    close it: every figure of droopmpc is written here."""
    for p in paths:
        fig.savefig(p, dpi=DPI, bbox_inches="tight")
    plt.close(fig)
    return list(paths)


def plot_run(folder: RunFolder, cfg: ExperimentConfig) -> list[Path]:
    steps, plant = folder.read_steps(), folder.read_plant()
    gains = (folder.status() or {}).get("gains", "")
    return save(run_figure(steps, plant, cfg, title=f"{gains} gains"), folder.path / "fig3")


def plot_study(folders: dict[str, RunFolder], cfg: ExperimentConfig, out: Path) -> list[Path]:
    """Both configurations in one column: power and energy of PV and of all FCs
    together, the batteries' stored energy, every unit's gain, mu."""

    data = {g: (f.read_steps(), f.read_plant()) for g, f in folders.items()}
    mg = cfg.microgrid
    T = cfg.topology
    schema = RunSchema.of(T)
    colour = unit_colours(T)
    F = "F" if len(T.switched) == 1 else "F,\\Sigma"
    steps0 = next(iter(data.values()))[0]
    regs = regions(steps0, mg.p_PV_max, mg.dT)
    style = {"adaptive": "-", "fixed": "--"}
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(5, 1, figsize=(3.5, 6.2), sharex=True)
        for ax in axes:
            _shade(ax, regs)
        for g, (steps, plant) in data.items():
            p = _coarse(plant)
            th = p["t"] / 3600
            p_F = sum(p[f"p_{n}"] for n in schema.switched)
            E_F = sum(p[f"E_{n}"] for n in schema.switched)
            axes[0].plot(th, p["p_PV"], color=COLOURS["PV"], ls=style[g], label=f"$p_{{PV}}$ {g}")
            axes[0].plot(th, p_F, color=COLOURS["F"], ls=style[g], label=f"$p_{{{F}}}$ {g}")
            axes[1].plot(th, p["E_PV"], color=COLOURS["PV"], ls=style[g], label=f"$E_{{PV}}$ {g}")
            axes[1].plot(th, E_F, color=COLOURS["F"], ls=style[g], label=f"$E_{{{F}}}$ {g}")
            axes[2].plot(plant["t"] / 3600, sum(plant[c] for c in schema.soc), color="k",
                         ls=style[g], label=g)
            for u in T.units:
                _stairs(axes[3], steps, f"chi_{u.name}", mg.dT, color=colour[u.name],
                        ls=style[g], label=rf"$\chi{subscript(u.name)}$ {g}")
            axes[4].plot(p["t"] / 3600, p["mu"], color="k" if g == "adaptive" else "0.5",
                         lw=0.5, label=g)
        for lim in (mg.mu_min, mg.mu_max):
            axes[4].axhline(lim, color="k", ls=":", lw=0.5)
        labels = ["power (pu)", "energy (pu h)",
                  "SoC (pu h)" if len(T.storage) == 1 else "stored, all (pu h)",
                  r"gain (rad/(s pu))", r"$\mu$ (rad/s)"]
        for ax, lab in zip(axes, labels, strict=True):
            ax.set_ylabel(lab)
            ax.legend(ncol=2, loc="upper left")
        axes[-1].set_xlabel("time (h)")
        fig.align_ylabels(axes)
        fig.tight_layout(h_pad=0.3)
    return save(fig, out / "study")


def colour_of(configuration: str) -> str:
    """The campaign figures' colour of a configuration, as its controller declares
    it (controller.registry); grey for one no longer registered."""
    c = configurations().get(configuration)
    return c.colour if c is not None else "0.3"


def plot_reliability(outcomes, cfg: ExperimentConfig, path: Path) -> list[Path]:
    """Per configuration, its mean FC energy per window (end state valued) against
    its mean shed load and its mean limit-violation samples per window; each mean
    with its 95 % bootstrap interval over the windows (the summary's resampling and
    seed), both ways. Energy against reliability in one look: down and left is
    better."""
    c = cfg.campaign
    valued = end_state_valued(sum(cfg.topology.x0().values()))
    panels = (("shed_energy_puh", "shed load per window (pu h)"),
              ("limit_violations", "limit-violation samples per window"))
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(1, 2, figsize=(7.0, 2.8))
        for ax, (key, label) in zip(axes, panels, strict=True):
            for g in c.configurations:
                runs = runs_of(outcomes, g)
                if not runs:
                    continue
                fc = np.array([valued(m) for m in runs])
                y = np.array([float(m[key]) for m in runs])
                (x_lo, x_hi), (y_lo, y_hi) = (bootstrap_ci(v, c.bootstrap_seed) if len(v) > 1
                                              else (v.mean(), v.mean()) for v in (fc, y))
                ax.errorbar(fc.mean(), y.mean(), xerr=[[fc.mean() - x_lo], [x_hi - fc.mean()]],
                            yerr=[[y.mean() - y_lo], [y_hi - y.mean()]], fmt="o", ms=3,
                            capsize=2, lw=0.8, color=colour_of(g),
                            label=f"{g} ({len(runs)} windows)")
            ax.set_xlabel("FC energy per window, end state valued (pu h)")
            ax.set_ylabel(label)
        axes[0].set_title(c.describe())
        fig.tight_layout()
        handles, labels = axes[0].get_legend_handles_labels()
        if handles:
            fig.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 0.0),
                       ncol=min(len(handles), 4))
    return save_as(fig, path)


def plot_box(outcomes, cfg: ExperimentConfig, path: Path) -> list[Path]:
    """Per configuration: the share of time the realised load and PV were above or
    below the box it planned for (means over its windows), and its limit-violation
    seconds and time outside the frequency band, inside and outside the box
    (summed): how much of what went wrong happened where the plan did not reach."""
    confs = [g for g in cfg.campaign.configurations
             if runs_of(outcomes, g) and all("box" in m for m in runs_of(outcomes, g))]
    parts = (("load", "above", "load above", "#555555"), ("load", "below", "load below",
                                                          "#aaaaaa"),
             ("pv", "above", "PV above", "#ff7f0e"), ("pv", "below", "PV below", "#ffc080"))
    y = np.arange(len(confs))
    with plt.rc_context(STYLE):
        # constrained layout: it makes room for the legends below the axes
        fig, axes = plt.subplots(1, 3, figsize=(7.0, 1.6 + 0.3 * max(len(confs), 2)),
                                 sharey=True, layout="constrained")
        left = np.zeros(len(confs))
        for sig, side, label, shade in parts:
            share = np.array([100 * np.mean([m["box"][sig][f"{side}_share"]
                                             for m in runs_of(outcomes, g)]) for g in confs])
            axes[0].barh(y, share, left=left, color=shade, label=label, height=0.6)
            left += share
        axes[0].set_xlabel("time outside the planned box (%)")
        for ax, key, label, colour in ((axes[1], "limit_violation_s", "limit violations (s)",
                                        "#d62728"),
                                       (axes[2], "band_s", "outside the band (s)", "#1f77b4")):
            for j, (where, alpha) in enumerate((("inside", 1.0), ("outside", 0.45))):
                v = [sum(m["box"][f"{key}_{where}"] for m in runs_of(outcomes, g))
                     for g in confs]
                ax.barh(y + (j - 0.5) * 0.36, v, height=0.36, color=colour, alpha=alpha,
                        label=f"{where} the box")
            ax.set_xlabel(f"{label}, all windows")
        axes[0].set_yticks(y, confs)
        axes[0].invert_yaxis()
        for ax in axes:
            ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.3), ncol=2, fontsize=5,
                      frameon=False)
        fig.suptitle(cfg.campaign.describe(), fontsize=7)
    return save_as(fig, path)


def plot_campaign(outcomes, cfg: ExperimentConfig, path: Path) -> list[Path]:
    """Per-window PV and FC energy of every configuration minus fixed gains, against
    the window's available PV (the paper's claim: adaptivity helps most when PV
    is scarce)."""

    confs = [g for g in cfg.campaign.configurations if g != "fixed"]
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(2, 1, figsize=(3.5, 4.2), sharex=True)
        for key, ax, label in (("pv_energy_puh", axes[0], r"$\Delta E_{PV}$ (pu h)"),
                               ("fc_energy_puh", axes[1], r"$\Delta E_F$ (pu h)")):
            ax.axhline(0.0, color="k", lw=0.5)
            for g in confs if "fixed" in cfg.campaign.configurations else ():
                pv, a, f = paired(outcomes, g, key)
                if len(pv):
                    ax.scatter(pv, a - f, s=6, color=colour_of(g),
                               label=f"{g} − fixed ({len(pv)} windows)", lw=0)
            ax.set_ylabel(label)
        axes[-1].set_xlabel("PV available in the window (pu h)")
        c = cfg.campaign
        axes[0].set_title(c.describe())
        fig.tight_layout(h_pad=0.3)
        handles, labels = axes[0].get_legend_handles_labels()
        if handles:  # below the axes, clear of the points
            fig.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 0.0),
                       ncol=1, markerscale=2)
    return save_as(fig, path)
