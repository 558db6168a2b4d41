"""The phasor plant written again in Python: a :class:`~plant.protocol.Plant` that
checks the FMU and the master.

:class:`ReferencePlant` states the equations of ``fmu/DroopMicrogrid/model.c``
(readme.md there; eq. (7a)-(7b) with the network, the limiters, the SoC bands,
the held batteries, load shedding and extra curtailment, the FC breaker and the
ramped references) a second time; the network and the balance at one instant
are :func:`plant.reference_ode.algebra`, which the Radau reference's
right-hand side uses too. It shares no code with the FMU and writes them
differently: absolute angles and complex phasors where model.c has angles
relative to the first battery; the PCC frequency by a central difference of the
PCC angle along the state's motion where model.c differentiates it in closed
form; scipy's DOP853 at tighter tolerances (rtol 1e-10) where the FMU has its
own Dormand-Prince 5(4). Where both agree, to the FMU's error, neither holds a
mistake the other lacks. ``tests/test_reference_plant.py`` compares them on a
scripted sequence and in the closed loop.

It is a reference, not a replacement: far slower than the FMU (4 s against
0.07 s for the 900 one-second steps of scripts/compare_reference_plant.py), and
no study runs it. ``droopmpc`` commands always run the FMU; only
:func:`cosim.engine.loop.run` takes another plant, through its ``plant``
argument.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields

import numpy as np
from scipy.integrate import solve_ivp

from microgrid import Topology
from microgrid.roles import UP_TIME

from .parameters import (
    CHI_START,
    INPUTS,
    LIMITER_ACTIVE,
    PIN_DEPTH,
    UP_TIME_TOL,
    PlantDynamics,
    unit_parameters,
)
from .protocol import PlantError, Sweeps, on_off
from .reference_ode import Algebra, LossOfSynchronismError, algebra

# the integrator's tolerances: two orders below the FMU's defaults (rtol 1e-8, atol
# 1e-10), so a difference between the two is the FMU's error
RTOL, ATOL = 1e-10, 1e-12
# the central difference of the PCC angle that gives the PCC frequency, s
FD_STEP = 1e-6
# a serialized state starts with this tag, then its length in float64 words
TAG = b"droopmpc-reference-plant-1\n"


class ReferencePlant(Sweeps):
    """The phasor plant of ``topology`` with the microgrid-wide ``dynamics``.

    ``parameters`` and ``inputs`` take the FMU's names (``x_0_B``, ``T_ramp``,
    ``u_F``, ``delta_F``, ...; :mod:`plant.generate`). The plant starts in the
    synchronized steady state of ``inputs`` (eq. (8)-(9)) at ``start_time``.
    """

    def __init__(self, topology: Topology, dynamics: PlantDynamics | None = None,
                 parameters: Mapping[str, float] | None = None,
                 inputs: Mapping[str, float] | None = None, start_time: float = 0.0):
        self.topology = topology
        units = topology.units
        self._n = n = len(units)
        self._names = [u.name for u in units]
        self._store = np.array([u.stores for u in units])
        self._switch = np.array([u.switched for u in units])
        self._bats = np.flatnonzero(self._store)
        self._fcs = np.flatnonzero(self._switch)
        # the parameters by their FMU names, then the ones given
        values = dict(asdict(dynamics or PlantDynamics()))
        for u in units:
            for f in unit_parameters(u):
                values[f"{f}_{u.name}"] = float(getattr(u, f))
        for name, v in (parameters or {}).items():
            if name not in values:
                raise PlantError(f"the plant has no parameter {name!r}")
            values[name] = _finite(name, v)
        self._p = values
        self._dyn = {f.name: values[f.name] for f in fields(PlantDynamics)}

        def per_unit(f, default=0.0):
            return np.array([values.get(f"{f}_{u.name}", default) for u in units])
        self._tau, self._X, self._V = per_unit("tau"), per_unit("X"), per_unit("V")
        self._pmin0, self._pmax0 = per_unit("p_min"), per_unit("p_max")
        self._xmin = np.array([values[f"x_min_{units[i].name}"] for i in self._bats])
        self._xmax = np.array([values[f"x_max_{units[i].name}"] for i in self._bats])
        # the units with a minimum up time (microgrid.roles.UP_TIME, src/uptime.c)
        self._up = np.array([self._names.index(u.name) for u in topology.having(UP_TIME)],
                            dtype=int)
        self._up_time = np.array([values[f"up_time_{self._names[i]}"] for i in self._up])
        self._on_since = -3600.0 * np.array([values[f"on_time_0_{self._names[i]}"]
                                             for i in self._up])
        self._early = np.zeros(len(self._up), dtype=bool)
        self._check_parameters()
        self.inputs = (*(f"u_{m}" for m in self._names), "u_PV",
                       *(f"chi_{m}" for m in self._names), "w_PV", "w_L",
                       *(f"delta_{self._names[i]}" for i in self._fcs))
        self.outputs = (
            *(f"p_{m}" for m in self._names), "p_PV", *(f"pm_{m}" for m in self._names),
            "mu", *(f"mu_{m}" for m in self._names),
            *(f"x_{self._names[i]}" for i in self._bats), *(f"E_{m}" for m in self._names),
            "E_PV", "E_L", "E_shed", "E_curt", "p_shed", "p_curt", "theta_0",
            *(f"u_ref_{m}" for m in self._names), "u_ref_PV",
            *(f"chi_ref_{m}" for m in self._names),
            *(f"lim_{m}" for m in self._names), *(f"lim_soc_{self._names[i]}" for i in self._bats),
            "shedding", *(f"t_on_{self._names[i]}" for i in self._up),
            *(f"early_{self._names[i]}" for i in self._up))
        # inputs: setpoints and gains per unit, the PV limit, the realised PV and
        # load, the FCs' bits (their defaults are the FMU's)
        self._u = np.zeros(n)
        self._chi = np.full(n, float(CHI_START))
        self._u_pv = self._w_pv = self._w_l = 0.0
        self._delta = np.zeros(n, dtype=bool)
        self._open = True
        self.set(**(inputs or {}))
        # the ramped references: u_i, u_PV, chi_i (model.c's order), each from a
        # value at a time towards its input
        self._connect(np.where(self._switch, self._delta, True))
        self._ramp_from, self._ramp_to = self._aims(), self._aims()
        self._ramp_t0 = np.full(2 * n + 1, -np.inf)
        self.time = float(start_time)
        self._h = 0.0  # the integrator's last full step (0: none yet)
        self._s = self._steady_start()
        self._out = self._outputs(self.time)

    # -- parameters and inputs -------------------------------------------------
    def _check_parameters(self) -> None:
        x0 = np.array([self._p[f"x_0_{self._names[i]}"] for i in self._bats])
        for b, i in enumerate(self._bats):
            name = self._names[i]
            if not self._xmin[b] < self._xmax[b]:
                raise PlantError(f"x_min_{name} = {self._xmin[b]:g} must be below "
                                 f"x_max_{name} = {self._xmax[b]:g}")
            if not self._xmin[b] <= x0[b] <= self._xmax[b]:
                raise PlantError(f"x_0_{name} = {x0[b]:g} must lie in [x_min_{name}, "
                                 f"x_max_{name}]")
        if not self._dyn["k_lim"] * self._tau.max() < 1.0:
            raise PlantError(f"k_lim = {self._dyn['k_lim']:g} must be below 1/max(tau) for "
                             "the power limiters to be stable")
        self._x0 = x0

    def set(self, **inputs: float) -> None:
        """Set inputs by name; they hold until changed (zero-order hold)."""
        self._check_open("set")
        for name, value in inputs.items():
            symbol, _, unit = name.partition("_")
            if name in ("u_PV", "w_PV", "w_L"):
                d = INPUTS[name]
                v = _in_range(name, value, d.lo, d.hi)
                if name == "u_PV":
                    self._u_pv = v
                elif name == "w_PV":
                    self._w_pv = v
                else:
                    self._w_l = v
            elif symbol in ("u", "chi") and unit in self._names:
                i = self._names.index(unit)
                d = INPUTS["u"] if symbol == "u" else INPUTS[
                    "chi_storage" if self._store[i] else "chi_switched"]
                v = _in_range(name, value, d.lo, d.hi)
                (self._u if symbol == "u" else self._chi)[i] = v
            elif symbol == "delta" and unit in self._names and self._switch[
                    self._names.index(unit)]:
                self._delta[self._names.index(unit)] = on_off(name, value)
            else:
                raise PlantError(f"the plant has no input {name!r}; inputs are "
                                 f"{', '.join(self.inputs)}")

    def _connect(self, on: np.ndarray) -> None:
        """Which units are connected (the FCs' breakers), and so each one's
        V_i V_0 / X_i in the network (0 when open)."""
        self._on = np.asarray(on, dtype=bool)
        self._a = np.where(self._on, self._V * self._dyn["V_0"] / self._X, 0.0)
        self._pmax_on = np.where(self._on, self._pmax0, 0.0)
        self._pmin_on = np.where(self._on, self._pmin0, 0.0)

    def _aims(self) -> np.ndarray:
        """Each ramped reference's input: u_i, u_PV, chi_i."""
        return np.concatenate([self._u, [self._u_pv], self._chi])

    # -- the ramped references (T_ramp) -------------------------------------------
    def _refs(self, t: float) -> np.ndarray:
        T = self._dyn["T_ramp"]
        out = self._ramp_to.copy()
        if not T > 0.0:
            return out
        j_pv = self._n
        for j in range(len(out)):
            if t >= self._ramp_t0[j] + T:
                continue
            frac = max((t - self._ramp_t0[j]) / T, 0.0)
            aim = min(self._ramp_to[j], self._w_pv) if j == j_pv else self._ramp_to[j]
            out[j] = self._ramp_from[j] + (aim - self._ramp_from[j]) * frac
        return out

    def _ramp_start(self, j: int, start: float, t: float) -> None:
        self._ramp_to[j] = self._aims()[j]
        self._ramp_from[j] = min(start, self._w_pv) if j == self._n else start
        self._ramp_t0[j] = t

    # -- state layout: theta_i, pm_i, p_PV, x_b, (xi_up, xi_lo)_i, E_i, E_PV, E_L,
    # E_shed, E_curt
    def _split(self, s: np.ndarray):
        n, nb = self._n, len(self._bats)
        th, pm, p_pv = s[:n], s[n:2 * n], s[2 * n]
        x = s[2 * n + 1:2 * n + 1 + nb]
        xi = s[2 * n + 1 + nb:4 * n + 1 + nb].reshape(n, 2)
        return th, pm, p_pv, x, xi

    def _steady_start(self) -> np.ndarray:
        """Eq. (8)-(9): mu = (P - sum u_i) / sum 1/chi_i over the connected units."""
        n, on = self._n, self._on
        p_pv = min(self._u_pv, self._w_pv)
        if np.any(on & self._switch & ~(self._chi > 0)):
            raise PlantError("a gain chi of an FC that is on must be positive")
        mu = (self._w_l - p_pv - self._u[on].sum()) / (1.0 / self._chi[on]).sum()
        p = np.where(on, self._u + mu / self._chi, 0.0)
        a = self._V * self._dyn["V_0"] / self._X
        if np.any(on & (np.abs(p) >= a)):
            raise PlantError("no synchronized start: a unit's power exceeds what its "
                             "coupling reactance can carry")
        th = np.where(on, np.arcsin(np.clip(p / a, -1, 1)), 0.0)
        return np.concatenate([th, p, [p_pv], self._x0, np.zeros(2 * n), np.zeros(n),
                               np.zeros(4)])

    # -- the network and the balance ---------------------------------------------
    def _algebra(self, s: np.ndarray) -> Algebra:
        """The network and the balance of the state ``s`` (reference_ode.algebra,
        with this plant's connected units and limits)."""
        n, nb = self._n, len(self._bats)
        return algebra(s[:n], s[2 * n], s[2 * n + 1:2 * n + 1 + nb], self._w_l, self._on,
                       self._a, self._pmax_on, self._pmin_on, self._bats, self._xmin,
                       self._xmax, self._dyn["x_band"])

    def _rhs(self, t: float, s: np.ndarray) -> np.ndarray:
        return self._derivatives(s, self._refs(t), self._algebra(s))

    def _derivatives(self, s: np.ndarray, refs: np.ndarray, alg: Algebra) -> np.ndarray:
        n, nb = self._n, len(self._bats)
        pm, p_pv = s[n:2 * n], s[2 * n]
        xi_up, xi_lo = s[2 * n + 1 + nb:4 * n + 1 + nb:2], s[2 * n + 2 + nb:4 * n + 1 + nb:2]
        on = self._on
        k_lim = self._dyn["k_lim"]
        d = np.empty_like(s)
        dth = -refs[n + 1:] * (pm - refs[:n] + xi_up + xi_lo) * on
        for i in np.flatnonzero(alg.held):  # drawn in to follow the leader while held
            drho = dth[alg.leader] - dth[i]
            if (alg.held[i] < 0 and drho > 0) or (alg.held[i] > 0 and drho < 0):
                dth[i] += min(abs(alg.p_net[i] - alg.p[i]) / PIN_DEPTH, 1.0) * drho
        d[:n] = dth
        d[n:2 * n] = (alg.p - pm) / self._tau * on
        d[2 * n] = (min(refs[n], self._w_pv) - p_pv) / self._dyn["tau_PV"]
        d[2 * n + 1:2 * n + 1 + nb] = -alg.p[self._bats] / 3600.0
        d[2 * n + 1 + nb:4 * n + 1 + nb:2] = k_lim * np.maximum(pm - alg.pmax, -xi_up) * on
        d[2 * n + 2 + nb:4 * n + 1 + nb:2] = k_lim * np.minimum(pm - alg.pmin, -xi_lo) * on
        d[4 * n + 1 + nb:5 * n + 1 + nb] = alg.p / 3600.0
        d[-4:] = ((p_pv - alg.p_curt) / 3600.0, self._w_l / 3600.0, alg.p_shed / 3600.0,
                  alg.p_curt / 3600.0)
        return d

    # -- outputs -------------------------------------------------------------------
    def _outputs(self, t: float) -> dict[str, float]:
        refs = self._refs(t)
        s = self._s
        try:
            alg = self._algebra(s)
        except LossOfSynchronismError as exc:
            raise self._lost(exc, t) from None
        ds = self._derivatives(s, refs, alg)
        n = self._n
        _, pm, p_pv, x, xi = self._split(s)
        # the PCC frequency -d theta_0/dt: a central difference of the PCC angle
        # along the state's motion, the angles taken relative to one unit so that
        # the difference sees only O(1) numbers
        ref = int(self._bats[0])
        th_idx = np.arange(n)

        def pcc_angle(state):
            rel = state.copy()
            rel[th_idx] -= state[ref]
            return self._algebra(rel).theta_0
        h = FD_STEP
        d_rel = (pcc_angle(s + h * ds) - pcc_angle(s - h * ds)) / (2 * h)
        mu = -(ds[ref] + d_rel)
        names = self._names
        E = s[4 * n + 1 + len(self._bats):5 * n + 1 + len(self._bats)]
        E_pv, E_l, E_shed, E_curt = s[-4:]
        out: dict[str, float] = {}
        for i, m in enumerate(names):
            out[f"p_{m}"] = float(alg.p[i])
            out[f"pm_{m}"] = float(pm[i])
            out[f"mu_{m}"] = float(-ds[i]) if self._on[i] else 0.0
            out[f"E_{m}"] = float(E[i])
            out[f"u_ref_{m}"] = float(refs[i])
            out[f"chi_ref_{m}"] = float(refs[n + 1 + i])
            out[f"lim_{m}"] = float(bool(self._on[i]) and bool(
                xi[i, 0] > LIMITER_ACTIVE or xi[i, 1] < -LIMITER_ACTIVE or alg.held[i]
                or alg.p_shed > 0 or alg.p_curt > 0))
        band = self._dyn["x_band"]
        for b, i in enumerate(self._bats):
            out[f"x_{names[i]}"] = float(x[b])
            out[f"lim_soc_{names[i]}"] = float(x[b] - self._xmin[b] < band or
                                               self._xmax[b] - x[b] < band)
        out.update(p_PV=float(p_pv - alg.p_curt), mu=float(mu), E_PV=float(E_pv),
                   E_L=float(E_l), E_shed=float(E_shed), E_curt=float(E_curt),
                   p_shed=float(alg.p_shed), p_curt=float(alg.p_curt),
                   theta_0=float(alg.theta_0), u_ref_PV=float(refs[n]),
                   shedding=float(alg.p_shed > 0 or alg.p_curt > 0))
        for k, i in enumerate(self._up):
            out[f"t_on_{names[i]}"] = float(t - self._on_since[k]) if self._on[i] else 0.0
            out[f"early_{names[i]}"] = float(self._early[k])
        return out

    def _lost(self, exc: LossOfSynchronismError, t: float) -> PlantError:
        P, R = exc.args
        return PlantError(f"loss of synchronism at t = {t:.6g} s: the units must carry "
                          f"|P| = {abs(P):.6g} pu but the network can transfer at most "
                          f"R = {R:.6g} pu")

    # -- stepping ------------------------------------------------------------------
    def _event(self, t: float) -> None:
        """What model.c's model_event does at a communication point: the references
        follow changed inputs, FCs switched on close their breaker at the PCC angle
        (power 0, filter and limiters reset, the setpoint ramped up from 0), FCs
        switched off drop out."""
        n = self._n
        # keep the angles near zero (only their differences matter): a whole turn off
        # every one, by the first battery's
        self._s[:n] -= 2 * math.pi * math.floor(self._s[self._bats[0]] / (2 * math.pi) + 0.5)
        aims = self._aims()
        now = self._refs(t)
        for j in range(2 * n + 1):
            if aims[j] != self._ramp_to[j]:
                self._ramp_start(j, now[j], t)
        for k, i in enumerate(self._up):   # src/uptime.c: the run timers
            if self._delta[i] and not self._on[i]:
                self._on_since[k], self._early[k] = t, False
            elif not self._delta[i] and self._on[i]:
                self._early[k] = t - self._on_since[k] < 3600.0 * self._up_time[k] - UP_TIME_TOL
        connecting = [i for i in self._fcs if self._delta[i] and not self._on[i]]
        if connecting:
            try:
                theta_0 = self._algebra(self._s).theta_0
            except LossOfSynchronismError:
                theta_0 = None
            for i in connecting:
                if theta_0 is not None:
                    self._s[i] = theta_0
                self._s[n + i] = 0.0
                self._s[2 * n + 1 + len(self._bats) + 2 * i:][:2] = 0.0
                self._connect(self._on | (np.arange(n) == i))
                self._ramp_start(i, 0.0, t)                 # the setpoint from 0
                self._ramp_start(n + 1 + i, self._chi[i], t)  # the gain at once
        for i in self._fcs:
            if not self._delta[i] and self._on[i]:
                self._connect(self._on & (np.arange(n) != i))
                self._s[n + i] = 0.0
                self._s[2 * n + 1 + len(self._bats) + 2 * i:][:2] = 0.0

    def step_to(self, t: float) -> None:
        """Advance to the communication point ``t`` (s), in pieces that end where a
        ramp ends (a kink in the right-hand side the integrator must not cross)."""
        self._check_open("step_to")
        t = float(t)
        if not (math.isfinite(t) and t > self.time):
            raise PlantError(f"t - time = {t - self.time!r} must be a finite number > 0 "
                             "(seconds)")
        self._event(self.time)
        T = self._dyn["T_ramp"]
        ends = sorted({e for e in self._ramp_t0 + T if self.time < e < t} if T > 0 else ())
        start = self.time
        for end in [*ends, t]:
            try:
                sol = solve_ivp(self._rhs, (start, end), self._s, method="DOP853",
                                rtol=RTOL, atol=ATOL,
                                first_step=min(self._h, end - start) if self._h else None)
            except LossOfSynchronismError as exc:
                self._open = False
                raise self._lost(exc, start) from None
            if not sol.success:
                self._open = False
                raise PlantError(f"the integration from t = {start:g} s failed: "
                                 f"{sol.message}")
            self._s = sol.y[:, -1].copy()
            # the next call starts with the last full step (the final one is cut to
            # land on the point): part of the state, so a resumed plant takes it too
            if len(sol.t) > 2:
                self._h = float(sol.t[-2] - sol.t[-3])
            start = end
        self.time = t
        self._out = self._outputs(t)

    def get_vector(self, names: tuple[str, ...]) -> np.ndarray:
        self._check_open("get_vector")
        return np.array([self._value(n) for n in names], dtype=float)

    def get_flags(self, names: tuple[str, ...]) -> np.ndarray:
        return self.get_vector(names).astype(int)

    def _value(self, name: str) -> float:
        if name in self._out:
            return self._out[name]
        if name in self.inputs:
            symbol, _, unit = name.partition("_")
            if name == "u_PV":
                return self._u_pv
            if name in ("w_PV", "w_L"):
                return self._w_pv if name == "w_PV" else self._w_l
            i = self._names.index(unit)
            return {"u": self._u, "chi": self._chi, "delta": self._delta}[symbol][i]
        if name in self._p:
            return self._p[name]
        raise PlantError(f"the plant has no variable {name!r}")

    # -- state ----------------------------------------------------------------------
    def _layout(self) -> bytes:
        """What a state belongs to: the topology and the parameters."""
        return hashlib.sha256(json.dumps([self.topology.to_tables(), self._p],
                                         sort_keys=True).encode()).digest()

    def serialize(self) -> bytes:
        self._check_open("serialize")
        words = np.concatenate([self._s, self._ramp_from, self._ramp_to, self._ramp_t0,
                                self._on, self._u, self._chi, self._delta,
                                [self._u_pv, self._w_pv, self._w_l, self._h],
                                self._on_since, self._early])
        return TAG + self._layout() + np.uint64(len(words)).tobytes() + words.tobytes()

    def deserialize(self, data: bytes, time: float) -> None:
        self._check_open("deserialize")
        head = len(TAG) + 32 + 8
        n, ns, nr = self._n, len(self._s), 2 * self._n + 1
        nu = len(self._up)
        size = ns + 3 * nr + 4 * n + 4 + 2 * nu
        if (not data.startswith(TAG) or data[len(TAG):len(TAG) + 32] != self._layout()
                or len(data) != head + 8 * size
                or int(np.frombuffer(data[head - 8:head], np.uint64)[0]) != size):
            raise PlantError("deserialize: the state is not one of this reference plant's "
                             "(another topology, other parameters, or not a state)")
        w = np.frombuffer(data[head:], dtype=float)
        parts = np.split(w, np.cumsum([ns, nr, nr, nr, n, n, n, n, 4, nu]))
        (self._s, self._ramp_from, self._ramp_to, self._ramp_t0, on, self._u, self._chi,
         delta, rest, self._on_since, early) = (p.copy() for p in parts)
        self._early = early.astype(bool)
        self._connect(on.astype(bool))
        self._delta = delta.astype(bool)
        self._u_pv, self._w_pv, self._w_l, self._h = (float(v) for v in rest)
        self.time = float(time)
        self._out = self._outputs(self.time)

    def _check_open(self, what: str) -> None:
        if not self._open:
            raise PlantError(f"{what}: the plant is closed (close() was called or a step "
                             "failed); create a new one")

    def close(self) -> None:
        self._open = False

    def __enter__(self) -> ReferencePlant:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _finite(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.floating) or not (
            math.isfinite(value)):
        raise PlantError(f"{name} = {value!r} must be a finite number")
    return float(value)


def _in_range(name: str, value, lo: float, hi: float) -> float:
    v = _finite(name, value)
    if not lo <= v <= hi:
        raise PlantError(f"{name} = {v!r} is outside its range [{lo:g}, {hi:g}]")
    return v


@dataclass(frozen=True)
class ReferenceFactory:
    """Reference plants of one topology (a :class:`~plant.protocol.PlantFactory`):
    what :func:`cosim.engine.loop.run` takes to run the loop against the Python
    statement of the plant instead of the FMU."""

    topology: Topology
    dynamics: PlantDynamics | None = None
    name: str = "reference"

    def open(self, parameters, inputs, start_time=0.0, instance_name="plant"
             ) -> ReferencePlant:
        return ReferencePlant(self.topology, self.dynamics, parameters, inputs, start_time)

    def identity(self) -> dict[str, str]:
        # the equations are this module: a resumed run's state belongs to its code
        with open(__file__, "rb") as f:
            return {"plant": self.name,
                    "plant_source_sha256": hashlib.sha256(f.read()).hexdigest()}

    def provenance(self) -> dict:
        return self.identity()

    def changed(self, recorded: Mapping) -> str | None:
        if recorded.get("plant") != self.name:
            return (f"the run started on another plant ({recorded.get('plant', 'the FMU')}), "
                    f"not the {self.name} plant (its saved state belongs to that one)")
        if recorded.get("plant_source_sha256") != self.identity()["plant_source_sha256"]:
            return ("the reference plant's code changed since the run started (its saved "
                    "state belongs to the old code)")
        return None
