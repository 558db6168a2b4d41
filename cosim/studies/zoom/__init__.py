"""Is the phasor plant right in the seconds after an update? A saved run's updates
replayed through both plants.

The phasor plant (``DroopMicrogrid``) integrates the droop law (7a)-(7b) on a
quasi-static network; the detailed plant (``DroopMicrogridEMT``) has each
inverter's LC filter and inner loops, the Q-V droop, RL lines, a PCC capacitor
and a grid-following PV unit with its PLL. Both are generated from the run's
topology. For each chosen interval k >= 1 of a saved run (every update by
default) both plants run ``SETTLE_S`` on the inputs applied before the update
(step k-1's setpoints, gains and FC bits, the PV and load of the run's last
sample before it), so that they are in its steady state, limiters included,
with each battery arriving at the state of charge the MPC measured at step k.
Then step k's decision is applied and both are stepped through the first
``window`` seconds on the run's communication points (refined, ``FINE``), fed
the run's realised PV and load. The replays are tables of the run's own format,
so the run's metric definitions apply to them unchanged.

The steady state a plant is measured against is that of eq. (8)-(9) for the
decision and the realised inputs, its load increased by what the network loses
(:func:`network_loss`; nothing in the phasor plant, about 1.7 % of a unit's
power at 1 pu in the detailed one), and mu_sync is the synchronized motion along
the ramped references (``[plant] T_ramp``). Per interval and plant:

- ``unit_mu_peak``, ``unit_mu_swing``, ``spread``: the connected units' own droop
  frequencies mu_i = -d theta_i/dt (defined alike in both plants): max |mu_i|,
  max |mu_i - mu_sync|, and the largest spread max_i mu_i - min_i mu_i (zero
  in synchronized motion);
- ``mu_peak``, ``mu_dev``, ``mu_swing``, ``outside_band``: the PCC frequency, the
  phasor plant's ``mu`` and the detailed plant's as its PLL measures it
  (``mu_pll``): max |mu|, max |mu - mu_ss|, max |mu - mu_sync|, and the time
  with |mu| above the band (s);
- ``pcc_mu_peak``, ``pcc_mu_swing``: the same of ``mu``, which in the detailed
  plant is the PCC voltage's instantaneous angle rate (a step of the load kicks
  it for a few milliseconds);
- ``excess``: the largest excess over a limit (pu, or pu h for a state of
  charge), as the run's metrics count it (an FC start-up is not below p_min),
  and ``excess_at``, which;
- ``settling``: the settling time of :func:`cosim.analyses.validate.settling`
  within the window (the window's length if a unit has not settled);
- ``error_<plant>``: why the replay failed, if it did (the row has no measures
  of that plant then).

Per interval: ``fc_switch`` (an FC switched on or off), ``limited_start`` (a
limiter, the SoC band or shedding held a unit at the update: a held unit's
frequency then depends on its limiter's history, not on the inputs, so the
replay's start can differ from the run's). Between the plants: ``dp_max`` (max
over units and samples of |p_phasor - p_detailed|, pu) with ``dp_unit`` and
``dp_t`` (s after the update), ``dp_end`` at the window's end, and ``dmu_max``,
``dmu_t`` of the PCC frequency. ``replay_dp`` and ``replay_dmu`` are the phasor
replay's largest differences from the saved run on the run's own points (when
replayed with the run's T_ramp): how close the start is to the state the run
had.
"""

from .measures import MEASURES, RunZoom, compare, measures, window_replays, zoom_run
from .replay import DETAILED_OUTPUTS, PLANTS, network_loss, replay
from .report import MANUAL, clean, for_manual, plot_zoom, summarise, table_markdown, zoom
from .windows import FINE, SETTLE_S, Window, ZoomSettings, fine_times, parse_intervals, windows

__all__ = ["DETAILED_OUTPUTS", "FINE", "MANUAL", "MEASURES", "PLANTS", "SETTLE_S", "RunZoom",
           "Window", "ZoomSettings", "clean", "compare", "fine_times", "for_manual",
           "measures", "network_loss", "parse_intervals", "plot_zoom", "replay",
           "summarise", "table_markdown", "window_replays", "windows", "zoom", "zoom_run"]
