"""The one-mode controlled-Lagrangian law of eqs. (10)-(20) in ball arithmetic (python-flint arb).

:class:`BallLaw` encloses the law's derived constants (``D``, ``c``, ``M-hat``, ``W-hat``, eq. 13's
coefficients) from the controller's floating-point model and gains taken as exact data, and
evaluates the shaped potential, kinetic energy, energy-shaping torque and the clipped energy rate
on balls, for the region-of-attraction proof of :mod:`microbeam.certify.attraction`. The
controller's own methods compute in floats, so these are their ball transcriptions; a test checks
them against the float path at sample points (tests/certify/test_attraction.py).
"""

from __future__ import annotations

import flint
import numpy as np

from microbeam.control.lagrangian import ControlledLagrangian

__all__ = ["BallLaw", "ball", "product_upper", "square"]


def ball(x: float) -> flint.arb:
    """The exact float ``x`` as a ball of radius 0.

    Parameters
    ----------
    x : float
        The value.

    Returns
    -------
    flint.arb
        ``x`` exactly.
    """
    return flint.arb(float(x))


def square(a: flint.arb) -> flint.arb:
    """``a^2`` with a non-negative lower end (``a * a`` loses it when the ball contains 0).

    Parameters
    ----------
    a : flint.arb
        The ball.

    Returns
    -------
    flint.arb
        An enclosure of ``a^2`` with lower end >= 0.
    """
    if a.lower() >= 0 or a.upper() <= 0:
        return a * a
    m = a.abs_upper()
    return flint.arb(0).union(m * m)


def product_upper(a: flint.arb, b: flint.arb) -> flint.arb:
    """An upper bound of ``x y`` over ``x`` in a, ``y`` in b: the largest corner product.

    Midpoint-radius multiplication overestimates a product of wide balls of known sign; the
    bilinear ``x y`` takes its extremes at the corners, each product enclosed in a ball.

    Parameters
    ----------
    a, b : flint.arb
        The ranges of x and y.

    Returns
    -------
    flint.arb
        A ball whose upper end bounds ``x y`` from above.
    """
    return max((x * y).upper() for x in (a.lower(), a.upper()) for y in (b.lower(), b.upper()))


class BallLaw:
    """The design law's constants of eqs. (10)-(20) in balls, from the controller's exact floats."""

    def __init__(self, ctrl: ControlledLagrangian, tau_max: float | None) -> None:
        m = np.asarray(ctrl.model.mass_matrix, dtype=float)
        g = ctrl.gains_si
        m11, m12, m22 = ball(m[0, 0]), ball(m[0, 1]), ball(m[1, 1])
        a1, a2, a3 = ball(g.a1), ball(g.a2), ball(g.a3)
        self.k1, self.k2 = ball(ctrl.model.K1), ball(ctrl.model.K2)
        self.eps, self.omega = ball(g.eps), ball(g.omega)
        self.d = m11 * a1 + m12 * a2  # eq. (11)
        self.c = (m11 * a2 + m12 * a3) / self.d
        det_a = a1 * a3 - a2 * a2
        self.mh = (a3 / det_a, -a2 / det_a, a1 / det_a)  # M-hat = inverse of eq. (10)
        det_m = m11 * m22 - m12 * m12
        minv_w = (-m12 / det_m, m11 / det_m)  # M^-1 W, W = (0, 1)
        self.w = (self.mh[0] * minv_w[0] + self.mh[1] * minv_w[1],
                  self.mh[1] * minv_w[0] + self.mh[2] * minv_w[1])  # W-hat of eq. (12)
        alpha, beta = m12 * a1 + m22 * a2, m12 * a2 + m22 * a3  # row 2 of M M-hat^-1
        self.alpha, self.k_s = alpha, self.eps * (alpha * self.c - beta)
        self.tau = None if tau_max is None else ball(tau_max)
        self.a = (a1, a3)

    def saddle(self) -> flint.arb:
        """``K1^2 / (4 K2 D)`` [J]: U-hat at the saddles ``q_f^2 = K1 / K2`` (``s = 0``)."""
        return self.k1 * self.k1 / (4 * self.k2 * self.d)

    def potential(self, qf: flint.arb, s: flint.arb) -> flint.arb:
        """U-hat of eq. (19) in ``(q_f, s)``, ``s = q_theta - theta_d - c q_f`` (eq. 11).

        Parameters
        ----------
        qf, s : flint.arb
            Modal deflection [m] and error coordinate s [rad].

        Returns
        -------
        flint.arb
            U-hat [J].
        """
        x = square(qf)
        return x * (self.k1 / 2 - self.k2 * x / 4) / self.d + self.eps * square(s) / 2

    def kinetic(self, vf: flint.arb, vt: flint.arb) -> flint.arb:
        """T-hat of eq. (18) as a sum of squares (its lower end stays >= 0 on any box).

        Parameters
        ----------
        vf, vt : flint.arb
            Modal and hub velocities [m/s, rad/s].

        Returns
        -------
        flint.arb
            T-hat [J].
        """
        h1, h12, h2 = self.mh
        return (h1 * square(vf + h12 / h1 * vt) + (h2 - h12 * h12 / h1) * square(vt)) / 2

    def u_es(self, qf: flint.arb, s: flint.arb) -> flint.arb:
        """Energy-shaping torque of eq. (13), ``-alpha (K1 q_f - K2 q_f^3) / D + k_s s`` [N m].

        Parameters
        ----------
        qf, s : flint.arb
            Modal deflection [m] and error coordinate s [rad].

        Returns
        -------
        flint.arb
            u_es [N m].
        """
        return -self.alpha * qf * (self.k1 - self.k2 * square(qf)) / self.d + self.k_s * s

    def rate_bound_ok(self, u: flint.arb, y: flint.arb) -> bool:
        """Whether every clip case the balls allow has a rate certainly <= 0 (module docstring).

        Parameters
        ----------
        u : flint.arb
            u_es [N m] on the box.
        y : flint.arb
            W-hat^T qdot on the box.

        Returns
        -------
        bool
            True when dE-hat/dt <= 0 is proved in every clip case.
        """
        if self.tau is None:
            return True  # -omega y^2
        tau, om = self.tau, self.omega
        v = u - om * y
        if v.upper() > tau.lower():  # clipped at +tau_max possible: y <= (u - tau) / omega
            yu = min(y.upper(), ((u - tau) / om).upper())
            if yu >= y.lower() and not product_upper(y.lower().union(yu), tau - u) <= 0:
                return False
        if v.lower() < -tau.upper():  # clipped at -tau_max possible: y >= (u + tau) / omega
            yl = max(y.lower(), ((u + tau) / om).lower())
            if yl <= y.upper() and not product_upper(yl.union(y.upper()), -tau - u) <= 0:
                return False
        return True

    def rate_clipped(self, u: flint.arb, y: flint.arb) -> flint.arb:
        """dE-hat/dt where the clip is certainly active, ``y (+-tau_max - u)``; NaN otherwise.

        Parameters
        ----------
        u : flint.arb
            u_es [N m].
        y : flint.arb
            W-hat^T qdot.

        Returns
        -------
        flint.arb
            dE-hat/dt [W], or NaN when the clip is not certainly active.
        """
        v = u - self.omega * y
        if v > self.tau or v < -self.tau:
            return y * ((self.tau if v > 0 else -self.tau) - u)
        return flint.arb.nan()
