"""The compiled inner loop of the hybrid simulation (numba, ``cache=True``, ``error_model="numpy"``).

Per sample ``k`` (all in the nondimensional units of the plant, torques in the units of the law):

1. read the outputs ``y = C x(kT) + sigma v`` (SI), clip them to the ADC range and round them to
   its step (observer only);
2. evaluate the law (eq. 15, with its cubic term) on the exact state or on the estimate ``xh``,
   with the compiled :func:`~microbeam.integrate.kernel_rhs.torque_lin` of the law's packed system;
3. saturate ``|u| <= tau_max``, round to the DAC step within its range (the *sent* command) and
   add the held driver noise (the *applied* torque);
4. integrate the nonlinear plant of eq. (4) over the period with fixed steps of the method of
   ``mk`` (classic RK4, :data:`~microbeam.integrate.rk_methods.RK4`, through the generated
   :func:`~microbeam.integrate.rk_codegen.fixed_step`) on the right-hand side every engine calls
   (:func:`~microbeam.integrate.kernel_rhs.rhs_v`, variant ``v``: the constant mass matrix of
   eq. 4 or the configuration-dependent one of the ``full`` kinetics), feedback gains zero and
   the held torque as ``tau0``: the previous command on ``[kT, kT + theta T)``, the delayed one after;
5. advance the observer ``xh[k+1] = Phi xh + Gamma1 u_s[k-d-1] + Gamma0 u_s[k-d] + L (y - C xh)``.

The kernel's inputs travel as named records (:class:`~microbeam.integrate.system_pack.KernelSystem`
for the plant and the law, :class:`HybridParams` for the rest).
The noise arrives pre-drawn (standard normals), so a run is a deterministic function of its
inputs and a seed reproduces it.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from microbeam.integrate.kernel_rhs import scratch_size, torque_lin
from microbeam.integrate.rk_codegen import fixed_step
from microbeam.integrate.status import Status
from microbeam.integrate.system_pack import KernelSystem

__all__ = ["HybridParams", "hybrid_kernel"]

_SUCCESS = int(Status.SUCCESS)
_DIVERGED = int(Status.DIVERGED)
_NONFINITE = int(Status.NONFINITE)


class HybridParams(NamedTuple):
    """Everything the sampled loop needs besides the plant, the law and the noise (a numba record).

    Attributes
    ----------
    n_stages : int
        Stages of the fixed-step method (its scratch rows).
    h1, n1, h2, n2 : float, int
        Step and number of steps before (``n1``, 0 without a fractional delay) and after the
        command switch within a period (nondimensional time).
    observe : bool
        Evaluate the law on the estimate (True) or on the state.
    u_to_plant : float
        Law torque unit / plant torque unit.
    law_cubic : numpy.ndarray
        ``(n, n, n)`` general cubic feedback of the law (zeros for the law of eq. 15).
    cy, sig_v, dq_v, lim_v : numpy.ndarray
        Output rows (SI on the plant state), noise deviations, ADC steps (0: none) and ranges.
    phi, g0, g1, gain, cd : numpy.ndarray
        Observer: sampled design model, gain on SI outputs, SI rows on the estimate.
    d : int
        Whole samples of delay.
    frac : bool
        A fractional delay (the period is split at ``theta T``).
    tau_max, dq_u, lim_u, sig_u : float
        Saturation, DAC step (0: none) and range, driver noise deviation (law units).
    bound : float
        Divergence bound on ``max |y_i|``.
    """

    n_stages: int
    h1: float
    n1: int
    h2: float
    n2: int
    observe: bool
    u_to_plant: float
    law_cubic: np.ndarray
    cy: np.ndarray
    sig_v: np.ndarray
    dq_v: np.ndarray
    lim_v: np.ndarray
    phi: np.ndarray
    g0: np.ndarray
    g1: np.ndarray
    gain: np.ndarray
    cd: np.ndarray
    d: int
    frac: bool
    tau_max: float
    dq_u: float
    lim_u: float
    sig_u: float
    bound: float


@njit(cache=True, error_model="numpy")
def _hold(mk, v, y, t, h, n_steps, tau, plant, lin, ks, tmp, w):  # pragma: no cover - compiled
    """``n_steps`` fixed steps of ``h`` under the held torque ``tau`` (the ``tau0`` of ``lin``); returns t."""
    lin[lin.shape[0] - 1] = tau  # tau0 is the last entry of the lin row (KernelSystem)
    m = y.shape[0]
    for _ in range(n_steps):
        fixed_step(mk, v, t, h, y, ks, tmp, plant, w, m)
        t += h
    return t


@njit(cache=True, error_model="numpy")
def _quantise(x, step, limit):  # pragma: no cover - compiled
    if x > limit:
        x = limit
    elif x < -limit:
        x = -limit
    if step > 0.0:
        x = step * np.round(x / step)
    return x


@njit(cache=True, error_model="numpy")
def hybrid_kernel(mk, v, y0, xh0, plant, law, prm, ev, eu, ys, xhs, ucmd, usent, yms):  # pragma: no cover
    """Run the sampled loop for ``len(eu)`` samples (module docstring); returns ``(status, n_done)``.

    Parameters
    ----------
    mk : numpy.signedinteger
        Marker of the fixed-step method (:data:`~microbeam.integrate.rk_codegen.FIXED_MARKERS`).
    v : numpy.integer
        Right-hand-side variant of the plant (:data:`~microbeam.integrate.kernel_rhs.VARIANTS`).
    y0, xh0 : ndarray
        Initial plant state (plant units) and estimate (design units).
    plant : KernelSystem
        The plant, packed, with zero feedback (its ``tau0`` is overwritten by the held torque).
    law : KernelSystem
        The law's closed loop, packed (its feedback row gives the torque, in the law's units).
    prm : HybridParams
        Steps, observer, sensors, delay, saturation and quantisation.
    ev, eu : ndarray
        Standard normals ``(n, n_y)`` and ``(n,)``.
    ys, xhs, ucmd, usent, yms : ndarray
        Outputs: states ``(n + 1, 2n_p)``, estimates ``(n + 1, n_d)``, commanded and sent torques
        ``(n,)`` (law units), measurements ``(n, n_y)``.
    """
    cy, sig_v, dq_v, lim_v = prm.cy, prm.sig_v, prm.dq_v, prm.lim_v
    phi, g0, g1, gain, cd = prm.phi, prm.g0, prm.g1, prm.gain, prm.cd
    law_cubic, observe, d = prm.law_cubic, prm.observe, prm.d
    n_samples = eu.shape[0]
    m = y0.shape[0]
    nd = xh0.shape[0]
    ny = cy.shape[0]
    y = y0.copy()
    xh = xh0.copy()
    lin = plant.lin.copy()
    pk = KernelSystem(plant.ints, plant.Minv, plant.K, lin, plant.cmat, plant.monos, plant.pairs, plant.inert,
                      plant.prof)
    ks = np.empty((prm.n_stages, m))
    tmp = np.empty(m)
    w = np.empty(scratch_size(plant.ints[0], plant.ints[2]))
    n_law = law.ints[0]
    t = 0.0
    xn = np.empty(nd)
    meas = np.empty(ny)
    innov = np.empty(ny)
    depth = d + 2
    applied = np.zeros(depth)
    sent = np.zeros(depth)
    ys[0] = y
    xhs[0] = xh
    for k in range(n_samples):
        for i in range(ny):
            v = sig_v[i] * ev[k, i]
            for j in range(m):
                v += cy[i, j] * y[j]
            meas[i] = _quantise(v, dq_v[i], lim_v[i])
            yms[k, i] = meas[i]
        xs = xh if observe else y
        u = torque_lin(xs, n_law, law.lin)
        nl = law_cubic.shape[0]
        for r in range(nl):
            for s in range(nl):
                for t in range(nl):
                    c = law_cubic[r, s, t]
                    if c != 0.0:
                        u += c * xs[r] * xs[s] * xs[t]
        ucmd[k] = u
        u = min(max(u, -prm.tau_max), prm.tau_max)
        u = _quantise(u, prm.dq_u, prm.lim_u)
        usent[k] = u
        sent[k % depth] = u
        applied[k % depth] = u + prm.sig_u * eu[k]
        u_new = applied[(k - d) % depth] if k >= d else 0.0
        u_old = applied[(k - d - 1) % depth] if k >= d + 1 else 0.0
        if prm.frac:
            t = _hold(mk, v, y, t, prm.h1, prm.n1, u_old * prm.u_to_plant, pk, lin, ks, tmp, w)
        t = _hold(mk, v, y, t, prm.h2, prm.n2, u_new * prm.u_to_plant, pk, lin, ks, tmp, w)
        if observe:
            s_new = sent[(k - d) % depth] if k >= d else 0.0
            s_old = sent[(k - d - 1) % depth] if k >= d + 1 else 0.0
            for r in range(ny):
                innov[r] = meas[r]
                for j in range(nd):
                    innov[r] -= cd[r, j] * xh[j]
            for i in range(nd):
                acc = g0[i] * s_new + g1[i] * s_old
                for j in range(nd):
                    acc += phi[i, j] * xh[j]
                for r in range(ny):
                    acc += gain[i, r] * innov[r]
                xn[i] = acc
            for i in range(nd):
                xh[i] = xn[i]
        ys[k + 1] = y
        xhs[k + 1] = xh
        ymax = 0.0
        for i in range(m):
            if not np.isfinite(y[i]):
                return _NONFINITE, k + 1
            ymax = max(ymax, abs(y[i]))
        if ymax > prm.bound:
            return _DIVERGED, k + 1
    return _SUCCESS, n_samples
