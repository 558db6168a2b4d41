"""An independent statement of the detailed plant's equations, in complex phasors.

``fmu/DroopMicrogridEMT/model.c`` writes the equations of its readme in d and q
components; this module writes the same equations once more in complex notation
(d + jq) with numpy, for what the FMU cannot give: its steady state and Jacobian,
so its eigenvalues (:func:`modes`, the small-signal check over the gain range),
and a second integration of the same model for the tests. Only the grid-forming
units, the lines, the PCC, the PV unit and the load are here, with every unit
connected and no limiter active (what a small-signal check linearises); the
energies are left out.

State, per unit i: the angle theta_i (absolute; the network frame is the first
battery's), filtered P and Q, the voltage controller's integral phi_i, the current
controller's integral gamma_i, filter current i_l, capacitor voltage v_o (unit
frame) and line current I (network frame), complex where marked; then the PV
unit's filtered power, PLL angle and integral, current (PLL frame, complex) and
the PCC voltage V (network frame, complex).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import root

from microgrid import Topology

from .parameters import DetailedDynamics

V_LOW = 0.5  # pu, as model.c: below it the constant-power load and PV use V_LOW


@dataclass(frozen=True)
class Operating:
    """The inputs a steady state is taken at (every unit connected)."""

    u: tuple[float, ...]
    chi: tuple[float, ...]
    w_L: float
    p_PV: float = 0.0


class DetailedModel:
    """The right-hand side of the detailed plant for one topology and parameters."""

    def __init__(self, topology: Topology, dynamics: DetailedDynamics | None = None):
        self.d = dynamics or DetailedDynamics()
        units = topology.units
        self.n = len(units)
        self.ref = len(topology.switched)          # the first battery
        self.tau = np.array([u.tau for u in units])
        self.X = np.array([u.X for u in units])
        self.V = np.array([u.V for u in units])
        # each inverter's rating in pu of the base: its largest power (model.c)
        self.s = np.maximum(np.array([max(u.p_max, -u.p_min) for u in units]), 0.1)
        # real layout: theta, pm, qm (n each), then complex phi, gamma, il, vo, I (n
        # each, as re/im pairs), PV power, PLL angle, PLL integral, PV current (re/im),
        # V (re/im)
        self.size = 3 * self.n + 10 * self.n + 1 + 2 + 2 + 2 + 1

    def _split(self, y):
        n = self.n
        th, pm, qm = y[:n], y[n:2 * n], y[2 * n:3 * n]
        z = y[3 * n:13 * n].reshape(5, n, 2)
        c = z[..., 0] + 1j * z[..., 1]
        k = 13 * n
        return (th, pm, qm, *c, y[k], y[k + 1], y[k + 2], y[k + 3] + 1j * y[k + 4],
                y[k + 5] + 1j * y[k + 6], y[k + 7])

    def _join(self, th, pm, qm, phi, gam, il, vo, I, p_pv, t_pll, e_pll, i_pv, V, vf2):
        z = np.stack([phi, gam, il, vo, I])
        return np.concatenate([th, pm, qm, np.stack([z.real, z.imag], -1).ravel(),
                               [p_pv, t_pll, e_pll, i_pv.real, i_pv.imag, V.real, V.imag,
                                vf2]])

    def rhs(self, y: np.ndarray, op: Operating) -> np.ndarray:
        d = self.d
        th, pm, qm, phi, gam, il, vo, I, p_pv, t_pll, e_pll, i_pv, V, vf2 = self._split(y)
        wn = d.omega_n
        chi, u = np.asarray(op.chi), np.asarray(op.u)
        w_dev = -chi * (pm - u)
        w = wn + w_dev
        w_R = w[self.ref]
        rot = np.exp(1j * (th - th[self.ref]))     # unit frame -> network frame
        io = I / rot
        s = vo * np.conj(io)
        p, q = s.real, s.imag
        # the inverter's own per-unit values, on the base: impedances / s, admittances * s
        sr = self.s
        x_k, r_k = d.x_c / sr + d.x_line, d.r_c / sr + d.r_line
        x_f, r_f, b_f = d.x_f / sr, d.r_f / sr, d.b_f * sr
        E = self.V - d.n_q / sr * qm
        vo_ref = E - (d.r_v / sr + 1j * (self.X - x_k)) * io
        ev = vo_ref - vo
        il_ref = d.F_ff * io + 1j * b_f * vo + d.K_pv * sr * ev + d.K_iv * sr * phi
        ei = il_ref - il
        vi = 1j * x_f * il + d.K_pc / sr * ei + d.K_ic / sr * gam
        dil = wn / x_f * (vi - vo - r_f * il) - 1j * w * il
        dvo = wn / b_f * (il - io) - 1j * w * vo
        dI = wn / x_k * (vo * rot - V - r_k * I) - 1j * w_R * I
        # PV: PLL frame e^{j t_pll} in the network frame
        v_pll = V * np.exp(-1j * t_pll)
        dw_pll = d.k_p_pll * v_pll.imag + d.k_i_pll * e_pll
        i_ref = (p_pv / max(v_pll.real, V_LOW)) + 0j
        I_pv = i_pv * np.exp(1j * t_pll)
        P, Q = op.w_L, d.tan_phi_L * op.w_L
        S = P + 1j * Q
        # constant power through the load's own control: a conductance P / V_f^2 with
        # V_f^2 the squared voltage through the lag tau_L
        I_L = ((1 - d.load_Z) * np.conj(S) * V / max(vf2, V_LOW ** 2)
               + d.load_Z * np.conj(S) / d.V_0 ** 2 * V)
        dV = wn / d.b_pcc * (I.sum() + I_pv - I_L) - 1j * w_R * V
        return self._join(w_dev, (p - pm) / self.tau, (q - qm) / self.tau, ev, ei, dil, dvo,
                          dI, (op.p_PV - p_pv) / d.tau_PV, wn + dw_pll - w_R,
                          v_pll.imag, (i_ref - i_pv) / d.tau_i_PV, dV,
                          (abs(V) ** 2 - vf2) / d.tau_L)

    def guess(self, op: Operating) -> np.ndarray:
        """The phasor plant's synchronized steady state (eq. (8)-(9)) carried
        through X_i to the PCC at angle 0, V_0 = 1; :func:`steady_state` polishes it."""
        d = self.d
        chi, u = np.asarray(op.chi), np.asarray(op.u)
        mu = (op.w_L - op.p_PV - u.sum()) / (1 / chi).sum()
        p = u + mu / chi
        th = np.arcsin(p * self.X / (self.V * d.V_0))
        x_k, r_k = d.x_c / self.s + d.x_line, d.r_c / self.s + d.r_line
        I_abs = (self.V * np.exp(1j * th) - d.V_0) / (d.r_v / self.s + r_k + 1j * self.X)
        vo = (d.V_0 + (r_k + 1j * x_k) * I_abs) * np.exp(-1j * th)
        io = I_abs * np.exp(-1j * th)
        il = io + 1j * d.b_f * self.s * vo
        s = vo * np.conj(io)
        return self._join(th, s.real, s.imag, np.zeros(self.n, complex),
                          np.zeros(self.n, complex), il, vo, I_abs * np.exp(-1j * th[self.ref]),
                          op.p_PV, -th[self.ref], -mu / d.k_i_pll, op.p_PV / d.V_0 + 0j,
                          d.V_0 * np.exp(-1j * th[self.ref]) + 0j, d.V_0 ** 2)

    def relative(self, y: np.ndarray, op: Operating) -> np.ndarray:
        """The right-hand side with every angle but the reference's relative to it
        (d(theta_i - theta_ref)/dt): the form whose steady state is zero."""
        dy = self.rhs(y, op)
        ref = dy[self.ref]
        dy[:self.n] -= ref
        dy[self.ref] = ref
        return dy

    def steady_state(self, op: Operating) -> np.ndarray:
        """The steady state of ``op``: every derivative zero but the reference
        battery's angle, which turns at the common frequency deviation."""
        y0 = self.guess(op)
        keep = np.ones(self.size, bool)
        keep[self.ref] = False

        def f(z):
            y = y0.copy()
            y[keep] = z
            return self.relative(y, op)[keep]

        sol = root(f, y0[keep], method="hybr", options={"xtol": 1e-13})
        if not sol.success:
            raise ValueError(f"no steady state of the detailed plant at {op}: {sol.message}")
        y = y0.copy()
        y[keep] = sol.x
        return y

    def jacobian(self, y: np.ndarray, op: Operating) -> np.ndarray:
        """d rhs / d y by central differences, without the reference angle (only
        angle differences enter)."""
        keep = np.flatnonzero(np.arange(self.size) != self.ref)
        J = np.empty((keep.size, keep.size))
        for col, j in enumerate(keep):
            h = 1e-6 * max(1.0, abs(y[j]))
            yp, ym = y.copy(), y.copy()
            yp[j] += h
            ym[j] -= h
            J[:, col] = (self.relative(yp, op)[keep] - self.relative(ym, op)[keep]) / (2 * h)
        return J

    def modes(self, op: Operating) -> np.ndarray:
        """The eigenvalues at the steady state of ``op``, 1/s."""
        y = self.steady_state(op)
        return np.linalg.eigvals(self.jacobian(y, op))
