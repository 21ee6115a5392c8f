"""The compiled inner loop of the hybrid simulation (numba, ``cache=True``, ``error_model="numpy"``).

Per sample ``k`` (all in the nondimensional units of the plant, torques in the units of the law):

1. read the outputs ``y = C x(kT) + sigma v`` (SI), clip them to the ADC range and round them to
   its step (observer only);
2. evaluate the law (eq. 15, with its cubic term) on the exact state or on the estimate ``xh``,
   with the compiled :func:`microbeam.integrate.rhs.torque`;
3. saturate ``|u| <= tau_max``, round to the DAC step within its range (the *sent* command) and
   add the held driver noise (the *applied* torque);
4. integrate the nonlinear plant of eq. (4) over the period with classic Runge-Kutta 4 steps of
   :func:`microbeam.integrate.rhs.rhs` (feedback gains zero, the held torque as ``tau0``; the
   constant mass matrix of eq. 4): the
   previous command on ``[kT, kT + theta T)``, the delayed one after;
5. advance the observer ``xh[k+1] = Phi xh + Gamma1 u_s[k-d-1] + Gamma0 u_s[k-d] + L (y - C xh)``.

The noise arrives pre-drawn (standard normals), so a run is a deterministic function of its
inputs and a seed reproduces it.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from microbeam.integrate.rhs import rhs, torque
from microbeam.integrate.status import Status

__all__ = ["hybrid_kernel"]

_SUCCESS = int(Status.SUCCESS)
_DIVERGED = int(Status.DIVERGED)
_NONFINITE = int(Status.NONFINITE)


@njit(cache=True, error_model="numpy")
def _rk4(y, h, n_steps, Minv, K, C, b, zero, tau, k1, k2, k3, k4, tmp):  # pragma: no cover - compiled
    m = y.shape[0]
    for _ in range(n_steps):
        rhs(y, k1, Minv, K, C, b, zero, zero, zero, zero, 0.0, tau)
        for i in range(m):
            tmp[i] = y[i] + 0.5 * h * k1[i]
        rhs(tmp, k2, Minv, K, C, b, zero, zero, zero, zero, 0.0, tau)
        for i in range(m):
            tmp[i] = y[i] + 0.5 * h * k2[i]
        rhs(tmp, k3, Minv, K, C, b, zero, zero, zero, zero, 0.0, tau)
        for i in range(m):
            tmp[i] = y[i] + h * k3[i]
        rhs(tmp, k4, Minv, K, C, b, zero, zero, zero, zero, 0.0, tau)
        for i in range(m):
            y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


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
def hybrid_kernel(
    y0,
    xh0,
    h1,
    n1,
    h2,
    n2,
    Minv,
    K,
    C,
    b,
    observe,
    law,
    law_cubic,
    u_to_plant,
    cy,
    sig_v,
    dq_v,
    lim_v,
    phi,
    g0,
    g1,
    gain,
    cd,
    d,
    frac,
    tau_max,
    dq_u,
    lim_u,
    sig_u,
    ev,
    eu,
    bound,
    ys,
    xhs,
    ucmd,
    usent,
    yms,
):  # pragma: no cover - compiled
    """Run the sampled loop for ``len(eu)`` samples (module docstring); returns ``(status, n_done)``.

    Parameters
    ----------
    y0, xh0 : ndarray
        Initial plant state (plant units) and estimate (design units).
    h1, n1, h2, n2 : float, int
        RK4 step and number of steps before (``n1``, 0 without a fractional delay) and after the
        command switch within a period.
    Minv, K, C, b : ndarray
        The plant (:class:`~microbeam.integrate.PolySystem` fields).
    observe : bool
        Evaluate the law on the estimate (True) or on the state.
    law : tuple
        ``PolySystem.params()`` of the law's closed loop (in the law's units).
    law_cubic : ndarray
        ``(n, n, n)`` general cubic feedback of the law (zeros for the law of eq. 15).
    u_to_plant : float
        Law torque unit / plant torque unit.
    cy, sig_v, dq_v, lim_v : ndarray
        Output rows (SI on the plant state), noise deviations, ADC steps (0: none) and ranges.
    phi, g0, g1, gain, cd : ndarray
        Observer: sampled design model, gain on SI outputs, SI rows on the estimate.
    d : int
        Whole samples of delay.
    frac : bool
        A fractional delay (the period is split at ``theta T``).
    tau_max, dq_u, lim_u, sig_u : float
        Saturation, DAC step (0: none) and range, driver noise deviation (law units).
    ev, eu : ndarray
        Standard normals ``(n, n_y)`` and ``(n,)``.
    bound : float
        Divergence bound on ``max |y_i|``.
    ys, xhs, ucmd, usent, yms : ndarray
        Outputs: states ``(n + 1, 2n_p)``, estimates ``(n + 1, n_d)``, commanded and sent torques
        ``(n,)`` (law units), measurements ``(n, n_y)``.
    """
    n_samples = eu.shape[0]
    m = y0.shape[0]
    nd = xh0.shape[0]
    ny = cy.shape[0]
    y = y0.copy()
    xh = xh0.copy()
    zero = np.zeros(b.shape[0])
    k1, k2, k3, k4, tmp = np.empty(m), np.empty(m), np.empty(m), np.empty(m), np.empty(m)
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
        u = torque(xh, *law) if observe else torque(y, *law)
        xs = xh if observe else y
        nl = law_cubic.shape[0]
        for r in range(nl):
            for s in range(nl):
                for t in range(nl):
                    c = law_cubic[r, s, t]
                    if c != 0.0:
                        u += c * xs[r] * xs[s] * xs[t]
        ucmd[k] = u
        u = min(max(u, -tau_max), tau_max)
        u = _quantise(u, dq_u, lim_u)
        usent[k] = u
        sent[k % depth] = u
        applied[k % depth] = u + sig_u * eu[k]
        u_new = applied[(k - d) % depth] if k >= d else 0.0
        u_old = applied[(k - d - 1) % depth] if k >= d + 1 else 0.0
        if frac:
            _rk4(y, h1, n1, Minv, K, C, b, zero, u_old * u_to_plant, k1, k2, k3, k4, tmp)
        _rk4(y, h2, n2, Minv, K, C, b, zero, u_new * u_to_plant, k1, k2, k3, k4, tmp)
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
        if ymax > bound:
            return _DIVERGED, k + 1
    return _SUCCESS, n_samples
