"""A proved region of attraction of the nonlinear one-mode loop with torque saturation (eqs. 4, 13-20).

On the one-mode model of eq. (4) (cubic stiffness included) with the controlled-Lagrangian law of
eq. (15) clipped to ``|tau| <= tau_max``, the shaped energy E-hat of eqs. (17)-(19) obeys exactly

    dE-hat/dt = y (sat(u_es - omega y) - u_es),    y = W-hat^T qdot,

(eq. 16 with any torque: E-hat's rate is affine in tau with slope y, and the matching of eqs. 6-9
makes it ``-omega y^2`` at ``tau = u_es - omega y``; docs/theory/proof.md). For a level ``c`` below
the saddle level ``K1^2 / (4 K2 D)`` the set

    S_c = {x : E-hat(x) <= c, |q_f| <= r_c},    r_c the smaller positive root of U-hat(q_f, s=0) = c,

is a compact union of components of ``{E-hat <= c}`` inside a box (:func:`covering_box`).
:func:`prove_level` shows ``dE-hat/dt <= 0`` on all of it by branch and bound in ball arithmetic
(python-flint arb): each sub-box of the 4-D state (nondimensional, :class:`~microbeam.scaling.Scales`)
is either outside the set (``E-hat > c`` proved) or every case of the clip that the box allows is
proved non-positive: unclipped, ``-omega y^2 <= 0``; clipped at ``+tau_max``, ``y (tau_max - u_es)``
with ``y`` contracted by the case's own condition ``u_es - omega y >= tau_max``; clipped at
``-tau_max`` likewise. The enclosures no longer depend on the velocities after the contraction, so
only the coordinates are bisected (the velocity extent stays whole: the proof covers every velocity
of the set). :func:`region_of_attraction` bisects ``c`` to the largest proved level and sets it
beside :func:`~microbeam.implement.saturation.lyapunov_level` and, when given, the simulated region.

The controller proved is the design law with the model's and gains' floating-point values taken as
exact data and every derived constant (``D``, ``c``, ``M-hat``, ``W-hat``, eq. 13's coefficients)
enclosed in balls; the floating-point law differs from it by rounding only.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import flint
import numpy as np

from microbeam.certify.ball_law import BallLaw, ball
from microbeam.control.lagrangian import ControlledLagrangian
from microbeam.errors import ConvergenceError, ParameterError
from microbeam.implement.saturation import LevelSet, SaturationRegion, lyapunov_level
from microbeam.roots import brentq
from microbeam.scaling import Scales

__all__ = ["AttractionEstimate", "LevelProof", "covering_box", "prove_level", "region_of_attraction"]


@dataclass(frozen=True)
class LevelProof:
    """Verdict of :func:`prove_level` on one level.

    Attributes
    ----------
    level_J : float
        The level ``c`` [J].
    verdict : str
        ``proved`` (dE-hat/dt <= 0 on all of S_c), ``counterexample`` (a state of S_c with
        dE-hat/dt > 0, both proved in balls), ``undecided`` (box budget spent) or ``beyond_saddle``.
    n_boxes : int
        Sub-boxes examined.
    witness : tuple of float or None
        The counterexample's SI state ``(q_f, q_theta - theta_d, qdot_f, qdot_theta)``.
    """

    level_J: float
    verdict: str
    n_boxes: int
    witness: tuple[float, ...] | None = None


def covering_box(ctrl: ControlledLagrangian, level_J: float,
                 tau_max: float | None = None) -> np.ndarray | None:
    """SI half-widths ``(q_f, s, qdot_f, qdot_theta)`` of a box holding S_c (centred at 0).

    ``|q_f| <= r_c`` (U-hat(q_f, s=0) = c, smaller root), ``|s| <= sqrt(2c/eps)`` with
    ``s = q_theta - theta_d - c q_f`` (eq. 11), and ``T-hat <= c`` gives
    ``|qdot_i| <= sqrt(2 c (M-hat^-1)_ii)`` (eqs. 10, 18, 19); each an upper end of a ball.

    Parameters
    ----------
    ctrl : ControlledLagrangian
        The one-mode design.
    level_J : float
        ``c`` [J] (> 0).
    tau_max : float, optional
        Saturation [N m] (does not change the box).

    Returns
    -------
    numpy.ndarray or None
        The half-widths [m, rad, m/s, rad/s]; None when ``c`` is not certainly below the saddle level.
    """
    law = BallLaw(ctrl, tau_max)
    c = ball(level_J)
    if law.k2 > 0 and not (c < law.saddle()):
        return None
    disc = law.k1 * law.k1 - 4 * law.k2 * c * law.d
    x = 2 * c * law.d / law.k1 if law.k2 == 0 else (law.k1 - disc.sqrt()) / law.k2
    if law.k2 > 0 and not (x.upper() < (law.k1 / law.k2).lower()):
        return None  # |q_f| <= r_c must stay short of the saddles q_f^2 = K1 / K2
    r = x.sqrt().upper()
    smax = (2 * c / law.eps).sqrt()
    out = [r, smax, (2 * c * law.a[0]).sqrt(), (2 * c * law.a[1]).sqrt()]
    return np.array([float(o.upper()) for o in out])


def _check(ctrl: object, tau_max: float | None) -> None:
    if not isinstance(ctrl, ControlledLagrangian):
        raise ParameterError(
            f"the region of attraction is proved for the one-mode controlled-Lagrangian law, got "
            f"{type(ctrl).__name__}; build one with design_controlled_lagrangian(model, gains)."
        )
    ok = isinstance(tau_max, int | float) and math.isfinite(tau_max) and tau_max > 0
    if tau_max is not None and not ok:
        raise ParameterError(f"tau_max = {tau_max!r} must be a finite torque > 0 [N m] or None.")
    if np.ndim(ctrl.D) != 0:
        raise ParameterError("the region of attraction is proved for one controller, not a batch; "
                             "design one model with one set of gains.")
    g = ctrl.gains_si
    a1, a2, a3 = float(g.a1), float(g.a2), float(g.a3)
    if not (float(g.eps) > 0 and float(g.omega) > 0 and a1 > 0 and a1 * a3 > a2 * a2 and float(ctrl.D) > 0):
        raise ParameterError(
            "E-hat is a Lyapunov candidate only with eps > 0, omega > 0, M-hat positive definite and "
            "D > 0 (eq. 26); design with gains that pass check_gains."
        )


def prove_level(ctrl: ControlledLagrangian, level_J: float, tau_max: float | None = None, *,
                max_boxes: int = 20000) -> LevelProof:
    """Prove ``dE-hat/dt <= 0`` on S_c by branch and bound, or find a proved counterexample.

    Parameters
    ----------
    ctrl : ControlledLagrangian
        The one-mode design (eqs. 5-20) on its design model (eq. 4).
    level_J : float
        The level ``c`` of E-hat (eq. 17) [J], > 0.
    tau_max : float, optional
        Saturation [N m]; None for the unsaturated law of eq. (15).
    max_boxes : int
        Budget of sub-boxes; ``undecided`` when spent.

    Returns
    -------
    LevelProof
        The verdict.
    """
    _check(ctrl, tau_max)
    if not (isinstance(level_J, int | float) and math.isfinite(level_J) and level_J > 0):
        raise ParameterError(f"level_J = {level_J!r} must be a finite energy > 0 [J].")
    if not (isinstance(max_boxes, int) and max_boxes >= 1):
        raise ParameterError(f"max_boxes = {max_boxes!r} must be an integer >= 1.")
    half = covering_box(ctrl, level_J, tau_max)
    if half is None:
        return LevelProof(level_J, "beyond_saddle", 0)
    law = BallLaw(ctrl, tau_max)
    sc = Scales.from_model(ctrl.model)
    s = np.asarray(sc.state, dtype=float)  # (q_f, q_theta, qdot_f, qdot_theta) units
    c = ball(level_J)
    unit = [ball(si) for si in s]
    # half-widths rounded up to powers of two: every bisection is then exact in floating point
    r0 = [2.0 ** math.ceil(math.log2(h / si * (1 + 1e-9))) for h, si in zip(half, s, strict=True)]
    vel = [flint.arb(0, r0[i]) * unit[i] for i in (2, 3)]  # the whole velocity extent, never split
    stack = deque([(0.0, 0.0, r0[0], r0[1])])  # widest first
    n = 0
    while stack:
        if n >= max_boxes:
            return LevelProof(level_J, "undecided", n)
        mf, mt, rf, rt = stack.popleft()
        if min(rf / r0[0], rt / r0[1]) < 2.0**-48:  # bisection would no longer be exact
            return LevelProof(level_J, "undecided", n)
        n += 1
        qf = flint.arb(mf, rf) * unit[0]
        sv = flint.arb(mt, rt) * unit[1]
        pot = law.potential(qf, sv)
        if pot.lower() > c.upper():
            continue  # outside S_c whatever the velocity (T-hat >= 0)
        u = law.u_es(qf, sv)
        y = law.w[0] * vel[0] + law.w[1] * vel[1]
        if law.rate_bound_ok(u, y):
            continue
        wit = _witness(law, c, mf, mt, unit)
        if wit is not None:
            return LevelProof(level_J, "counterexample", n, wit)
        if rf / r0[0] >= rt / r0[1]:
            stack += [(mf - rf / 2, mt, rf / 2, rt), (mf + rf / 2, mt, rf / 2, rt)]
        else:
            stack += [(mf, mt - rt / 2, rf, rt / 2), (mf, mt + rt / 2, rf, rt / 2)]
    return LevelProof(level_J, "proved", n)


def _witness(law: BallLaw, c: flint.arb, mf: float, mt: float, unit: list) -> tuple[float, ...] | None:
    """A state at the box centre with a small velocity along -+W-hat where dE-hat/dt > 0 is proved."""
    if law.tau is None:
        return None
    qf, sv = ball(mf) * unit[0], ball(mt) * unit[1]
    pot = law.potential(qf, sv)
    u = law.u_es(qf, sv)
    if not (abs(u) > law.tau) or not (pot < c):
        return None
    w2 = law.w[0] * law.w[0] + law.w[1] * law.w[1]
    sign = -1.0 if u > 0 else 1.0
    for frac in (0.5, 0.1, 0.01):  # y = sign * frac * (|u| - tau) / omega keeps the clip active
        y = float((sign * frac * (abs(u) - law.tau) / law.omega).mid())
        vf, vt = ball(float((law.w[0] / w2).mid()) * y), ball(float((law.w[1] / w2).mid()) * y)
        e = pot + law.kinetic(vf, vt)
        rate = law.rate_clipped(u, law.w[0] * vf + law.w[1] * vt)
        if e < c and rate > 0:
            return (float(qf.mid()), float((sv + law.c * qf).mid()), float(vf.mid()), float(vt.mid()))
    return None


@dataclass(frozen=True)
class AttractionEstimate:
    """The proved region of attraction beside the Lyapunov estimate and the simulated region.

    Attributes
    ----------
    proved_level_J : float
        Largest level ``c`` of E-hat (eq. 17) proved by :func:`prove_level` [J]; ``inf`` (global)
        for a hardening beam (``K2 <= 0``) without saturation.
    proved_q_f0_m : float
        The initial deflection (other coordinates at the set point) on its boundary [m].
    upper_level_J : float
        Smallest level examined that was not proved [J] (``inf`` if none).
    upper_verdict : str
        Its verdict (``counterexample``, ``undecided``, ``beyond_saddle`` or ``none``).
    saddle_level_J : float
        ``K1^2 / (4 K2 D)`` [J] (``inf`` without softening, ``K2 <= 0``).
    n_boxes : int
        Sub-boxes examined over the bisection.
    tau_max : float or None
        Saturation [N m].
    level_set : LevelSet or None
        Today's estimate (:func:`~microbeam.implement.saturation.lyapunov_level`), with saturation
        (None where it fails, as on a softening beam whose energy does not grow along ``q_f``).
    simulated_q_f0_m : float or None
        The simulated region's extent along ``q_f0`` (:class:`SaturationRegion`), when given.
    proved_inside_simulated : bool or None
        Whether every simulated initial state with ``E-hat < proved_level_J`` converged.
    """

    proved_level_J: float
    proved_q_f0_m: float
    upper_level_J: float
    upper_verdict: str
    saddle_level_J: float
    n_boxes: int
    tau_max: float | None
    level_set: LevelSet | None = None
    simulated_q_f0_m: float | None = None
    proved_inside_simulated: bool | None = None

    def to_dict(self) -> dict:
        """JSON-friendly dict (SI)."""
        ls = self.level_set
        glob = math.isinf(self.proved_level_J)
        return {
            "proved_level_J": None if glob else self.proved_level_J,
            "proved_q_f0_m": None if glob else self.proved_q_f0_m,
            "global": glob,
            "upper_level_J": self.upper_level_J if math.isfinite(self.upper_level_J) else None,
            "upper_verdict": self.upper_verdict,
            "saddle_level_J": self.saddle_level_J if math.isfinite(self.saddle_level_J) else None,
            "n_boxes": self.n_boxes,
            "tau_max_N_m": self.tau_max,
            "lyapunov_level_J": None if ls is None else ls.energy_J,
            "lyapunov_q_f0_m": None if ls is None else ls.q_f0_m,
            "simulated_q_f0_m": self.simulated_q_f0_m,
            "proved_inside_simulated_region": self.proved_inside_simulated,
        }


def _q_f0(ctrl: ControlledLagrangian, level_J: float, qmax: float) -> float:
    """``q_f`` with ``E-hat(q_f, theta_d, 0, 0) = c`` on ``(0, qmax]`` [m]."""
    def f(a: float) -> float:
        return float(ctrl.energy(np.array([a, ctrl.target_angle]), np.zeros(2))) - level_J

    return brentq(f, 0.0, qmax, xtol=1e-15 * qmax) if f(qmax) > 0 else qmax


def region_of_attraction(ctrl: ControlledLagrangian, tau_max: float | None = None, *,
                         region: SaturationRegion | None = None, rel_tol: float = 1e-3,
                         max_boxes: int = 20000) -> AttractionEstimate:
    """Bisect the level ``c`` to the largest S_c on which ``dE-hat/dt <= 0`` is proved.

    Parameters
    ----------
    ctrl : ControlledLagrangian
        The one-mode design (eqs. 5-20).
    tau_max : float, optional
        Saturation [N m]; None for the unsaturated law (the level is then bounded by the saddle).
    region : SaturationRegion, optional
        A simulated region (:func:`~microbeam.implement.saturation.saturation_region`) to compare.
    rel_tol : float
        Bisection stops when ``upper - proved <= rel_tol * upper``, in (0, 0.5).
    max_boxes : int
        Box budget of each level's proof (>= 1).

    Returns
    -------
    AttractionEstimate
        The proved level, the first failing level and the comparisons.
    """
    _check(ctrl, tau_max)
    if not 0 < rel_tol < 0.5:
        raise ParameterError(f"rel_tol = {rel_tol!r} must lie in (0, 0.5), e.g. 1e-3.")
    if not (isinstance(max_boxes, int) and max_boxes >= 1):
        raise ParameterError(f"max_boxes = {max_boxes!r} must be an integer >= 1.")
    if region is not None and region.impl.tau_max != tau_max:
        raise ParameterError(f"region was simulated with tau_max = {region.impl.tau_max!r}, not {tau_max!r}.")
    law = BallLaw(ctrl, tau_max)
    saddle = float(law.saddle().lower()) if law.k2 > 0 else math.inf
    level = None
    if tau_max is not None:
        try:
            with np.errstate(over="ignore", invalid="ignore"):  # its search may overflow, then fail
                level = lyapunov_level(ctrl, tau_max)
        except (ConvergenceError, ParameterError):  # inputs checked above: its search along q_f
            level = None  # assumes E-hat grows without bound, which a softening beam's does not
    lo, hi, verdict, boxes = 0.0, saddle, "beyond_saddle" if math.isfinite(saddle) else "none", 0
    if tau_max is None and not math.isfinite(saddle):
        # hardening beam, no clip: E-hat is radially unbounded and dE-hat/dt = -omega y^2 <= 0
        # everywhere; one level's proof checks the argument, every level holds alike
        p = prove_level(ctrl, float(Scales.from_model(ctrl.model).energy), None, max_boxes=max_boxes)
        if p.verdict == "proved":
            return AttractionEstimate(math.inf, math.inf, math.inf, "none", saddle, p.n_boxes, None)
    if not math.isfinite(hi):  # no saddle: grow until a level fails
        guess = level.energy_J if level is not None else float(Scales.from_model(ctrl.model).energy)
        for _ in range(60):
            p = prove_level(ctrl, guess, tau_max, max_boxes=max_boxes)
            boxes += p.n_boxes
            if p.verdict != "proved":
                hi, verdict = guess, p.verdict
                break
            lo, guess = guess, 2 * guess
    if math.isfinite(hi):
        while hi - lo > rel_tol * hi:
            mid = 0.5 * (lo + hi)
            p = prove_level(ctrl, mid, tau_max, max_boxes=max_boxes)
            boxes += p.n_boxes
            if p.verdict == "proved":
                lo = mid
            else:
                hi, verdict = mid, p.verdict
    qmax = math.sqrt(float(law.k1.mid() / law.k2.mid())) if math.isfinite(saddle) else 1.0
    q0 = _q_f0(ctrl, lo, qmax) if lo > 0 else 0.0
    sim = inside = None
    if region is not None:
        ds = region.dataset
        sim = region.simulated_q_f0_m
        inside = bool(np.all(ds.converged.values[ds.initial_energy.values < lo]))
    return AttractionEstimate(lo, q0, hi, verdict, saddle, boxes, tau_max, level, sim, inside)
