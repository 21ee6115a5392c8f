"""Robustness certificate of a controller over an uncertainty set (docs/tuning.md, "The certificate").

The worst case over a box of parameter changes (eq. 28) is not always at a vertex: a decay rate
can dip where two eigenvalues meet inside the box. :func:`certify` therefore evaluates

1. the ``2^d`` vertices,
2. a dense tensor grid (vertices and the nominal point included),
3. a local minimisation of the decay rate ``-max Re(lambda)`` (a maximisation of the spectral
   abscissa) started from the worst grid points (bounded Brent for one parameter, bounded
   Nelder-Mead for several),

reports each, and takes the smallest rate found as the worst case. It then confirms the worst
point by a nonlinear simulation (:func:`microbeam.simulate.simulate`) started on the slowest
eigenvector of the linearised loop there (scaled to a nondimensional state norm of
``amplitude / h``: the elastic energy of a first-mode deflection ``amplitude``): the envelope of
that mode along the nonlinear trajectory, the modulus of its modal coordinate (projection on the
left eigenvector), must decay at the predicted rate ``max Re(lambda)``. The
stated tolerance bounds how much worse any other point of the set may be (checked in the tests
with a finer independent grid).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize, minimize_scalar

from microbeam.closed_loop import Controller, linearize
from microbeam.control.tune.confirmation import NonlinearConfirmation, confirm_worst_point
from microbeam.control.tune.uncertainty import UncertaintySet
from microbeam.docstrings import filldoc
from microbeam.errors import ParameterError
from microbeam.model.plant import Plant

__all__ = ["Certificate", "SetEvaluation", "certify", "set_decay"]

#: Relative tolerance of the certified worst case (plus 1e-9 omega_1 in absolute terms).
CERTIFICATE_RTOL = 1e-3


@filldoc
def set_decay(controller: Controller, plant: Plant, uncertainty: UncertaintySet, points: np.ndarray):
    """Decay rate ``-max Re(lambda)`` [1/s] and smallest damping ratio at each point of a set.

    Parameters
    ----------
    {controller_one}
    {plant_nominal}
    uncertainty : UncertaintySet
        The set the points belong to (names of the coordinates).
    points : numpy.ndarray
        ``(n, d)`` relative changes.

    Returns
    -------
    tuple of numpy.ndarray
        ``(decay (n,), damping (n,))``.
    """
    pts = np.atleast_2d(np.asarray(points, dtype=float))
    ev = linearize(plant.with_changes(uncertainty.changes(pts)), controller).eigenvalues
    ev = np.broadcast_to(ev, (len(pts), ev.shape[-1]))
    with np.errstate(invalid="ignore", divide="ignore"):
        zeta = np.nan_to_num(np.min(-ev.real / np.abs(ev), axis=-1), nan=0.0)
    return -ev.real.max(axis=-1), zeta


@dataclass(frozen=True, eq=False)
class SetEvaluation:
    """One stage of the certificate: the points evaluated and their decay rates.

    Attributes
    ----------
    stage : str
        ``"vertices"``, ``"grid"`` or ``"local"``.
    points : numpy.ndarray
        ``(n, d)`` relative changes.
    decay : numpy.ndarray
        ``(n,)`` decay rates [1/s].
    evaluations : int
        Closed loops linearised in this stage.
    """

    stage: str
    points: np.ndarray
    decay: np.ndarray
    evaluations: int

    @property
    def worst_decay(self) -> float:
        """Smallest decay rate of the stage [1/s]."""
        return float(np.min(self.decay))

    @property
    def worst_point(self) -> np.ndarray:
        """Where it is attained, ``(d,)``."""
        return self.points[int(np.argmin(self.decay))]

    def to_dict(self, uncertainty: UncertaintySet) -> dict:
        """JSON-friendly summary (worst rate and point, number of points and evaluations).

        Parameters
        ----------
        uncertainty : UncertaintySet
            The set (names of the coordinates).
        """
        return {
            "worst_decay_rate_1_s": self.worst_decay,
            "worst_point": uncertainty.point_dict(self.worst_point),
            "n_points": len(self.points),
            "evaluations": self.evaluations,
        }


@dataclass(frozen=True, eq=False)
class Certificate:
    """Result of :func:`certify`.

    Attributes
    ----------
    uncertainty : UncertaintySet
        The certified set.
    vertices, grid, local : SetEvaluation
        The three stages.
    nominal_decay_rate : float
        Decay rate of the nominal loop [1/s].
    worst_case_damping_ratio : float
        Smallest damping ratio on the vertices and the grid [-].
    tolerance : float
        Stated tolerance [1/s]: no point of the set has a decay rate below
        ``worst_case_decay_rate - tolerance`` (to the resolution of the grid and local search).
    nonlinear : NonlinearConfirmation or None
        The simulation of the worst point.
    """

    uncertainty: UncertaintySet
    vertices: SetEvaluation
    grid: SetEvaluation
    local: SetEvaluation
    nominal_decay_rate: float
    worst_case_damping_ratio: float
    tolerance: float
    nonlinear: NonlinearConfirmation | None = None

    @property
    def worst_stage(self) -> SetEvaluation:
        """The stage with the smallest decay rate."""
        return min((self.vertices, self.grid, self.local), key=lambda s: s.worst_decay)

    @property
    def worst_case_decay_rate(self) -> float:
        """Certified worst-case decay rate over the set [1/s] (< 0: unstable somewhere)."""
        return self.worst_stage.worst_decay

    @property
    def worst_case_point(self) -> dict[str, float]:
        """Where it is attained: parameter -> relative change."""
        return self.uncertainty.point_dict(self.worst_stage.worst_point)

    @property
    def stable(self) -> bool:
        """Whether every evaluated point is asymptotically stable."""
        return self.worst_case_decay_rate > 0

    @property
    def evaluations(self) -> int:
        """Closed loops linearised."""
        return self.vertices.evaluations + self.grid.evaluations + self.local.evaluations

    def to_dict(self) -> dict:
        """JSON-friendly dict."""
        u = self.uncertainty
        return {
            "set": u.to_dict(),
            "worst_case_decay_rate_1_s": self.worst_case_decay_rate,
            "worst_case_point": self.worst_case_point,
            "worst_stage": self.worst_stage.stage,
            "stable": self.stable,
            "tolerance_1_s": self.tolerance,
            "nominal_decay_rate_1_s": self.nominal_decay_rate,
            "worst_case_damping_ratio": self.worst_case_damping_ratio,
            "vertices": self.vertices.to_dict(u),
            "grid": self.grid.to_dict(u),
            "local": self.local.to_dict(u),
            "nonlinear_confirmation": None if self.nonlinear is None else self.nonlinear.to_dict(),
        }

    @filldoc
    def plot(self, ax=None):
        """Draw the decay rate over the set (:func:`microbeam.figures.plot_certificate`).

        {section_plot_ax}
        """
        from microbeam.figures import plot_certificate

        return plot_certificate(self, ax)


def _starts(decay: np.ndarray, points: np.ndarray, n: int) -> list[int]:
    """Indices of up to n worst grid points; for one parameter, local minima of the sorted grid."""
    order = np.argsort(decay, kind="stable")
    if points.shape[1] == 1:
        srt = np.argsort(points[:, 0], kind="stable")
        d = decay[srt]
        is_min = np.r_[True, d[1:] <= d[:-1]] & np.r_[d[:-1] <= d[1:], True]
        cand = set(srt[is_min].tolist())
        order = [i for i in order if i in cand]
    return [int(i) for i in order[:n]]


def _local(controller, plant, uncertainty, points, decay, n_starts) -> SetEvaluation:
    lo, hi = np.asarray(uncertainty.lo), np.asarray(uncertainty.hi)
    found, values, count = [], [], 0

    def f(p: np.ndarray) -> float:
        nonlocal count
        count += 1
        return float(set_decay(controller, plant, uncertainty, np.clip(p, lo, hi)[None])[0][0])

    step = (hi - lo) / max(2, round(len(points) ** (1.0 / uncertainty.dimension)) - 1)
    for i in _starts(decay, points, n_starts):
        p0 = points[i]
        if uncertainty.dimension == 1:
            a, b = max(lo[0], p0[0] - step[0]), min(hi[0], p0[0] + step[0])
            r = minimize_scalar(lambda t: f(np.array([t])), bounds=(a, b), method="bounded",
                                options={"xatol": 1e-5 * (hi[0] - lo[0])})
            x, v = np.array([r.x]), float(r.fun)
        else:
            simplex = np.vstack(
                [p0]
                + [
                    np.clip(p0 + np.eye(len(p0))[k] * step[k] * (1 if p0[k] < hi[k] else -1), lo, hi)
                    for k in range(len(p0))
                ]
            )
            r = minimize(
                f,
                p0,
                method="Nelder-Mead",
                bounds=list(zip(lo, hi, strict=True)),
                options={"initial_simplex": simplex, "maxfev": 60 * len(p0), "xatol": 1e-6, "fatol": 0.0},
            )
            x, v = np.clip(r.x, lo, hi), float(r.fun)
        if v > decay[i]:  # never report a local result worse than its start
            x, v = p0, float(decay[i])
        found.append(x)
        values.append(v)
    return SetEvaluation("local", np.array(found), np.array(values), count)


@filldoc
def certify(
    controller: Controller,
    plant: Plant,
    uncertainty: UncertaintySet,
    *,
    n_grid: int | None = None,
    n_starts: int = 3,
    confirm: bool = True,
    amplitude: float = 1e-7,
    max_periods: float = 400.0,
) -> Certificate:
    """Certify a fixed controller over an uncertainty set (see the module docstring).

    Parameters
    ----------
    {controller_one}
    {plant_nominal}
    uncertainty : UncertaintySet
        The set of relative changes (eq. 28).
    n_grid : int, optional
        Grid points per axis; default ``min(401, 4000^(1/d))``.
    n_starts : int
        Local searches from the worst grid points.
    confirm : bool
        Run the nonlinear confirmation of the worst point.
    amplitude : float
        Size of its initial state along the slowest eigenvector [m]: the nondimensional state norm
        is ``amplitude / h``.
    max_periods : float
        Longest horizon of that simulation, in periods of the first locked mode.

    Returns
    -------
    Certificate
        The stages, the worst case, its tolerance and the nonlinear confirmation.
    """
    if not isinstance(plant, Plant):
        raise ParameterError(f"plant must be a microbeam.Plant, got {type(plant).__name__}.")
    if isinstance(n_starts, bool) or not isinstance(n_starts, int) or n_starts < 1:
        raise ParameterError(f"n_starts = {n_starts!r} must be an integer >= 1.")
    d = uncertainty.dimension
    n_grid = n_grid if n_grid is not None else max(3, min(401, int(4000 ** (1.0 / d))))
    vert = uncertainty.vertices()
    dv, zv = set_decay(controller, plant, uncertainty, vert)
    grid = uncertainty.grid(n_grid)
    dg, zg = set_decay(controller, plant, uncertainty, grid)
    nominal = float(dg[int(np.flatnonzero(np.all(grid == 0.0, axis=1))[0])])
    local = _local(controller, plant, uncertainty, grid, dg, n_starts)
    stages = (
        SetEvaluation("vertices", vert, dv, len(vert)),
        SetEvaluation("grid", grid, dg, len(grid)),
        local,
    )
    worst = min(s.worst_decay for s in stages)
    tol = CERTIFICATE_RTOL * abs(worst) + 1e-9 * abs(plant.model.omega1)
    cert = Certificate(
        uncertainty=uncertainty,
        vertices=stages[0],
        grid=stages[1],
        local=local,
        nominal_decay_rate=nominal,
        worst_case_damping_ratio=float(min(zv.min(), zg.min())),
        tolerance=float(tol),
    )
    if confirm:
        conf = confirm_worst_point(controller, plant, cert.worst_case_point, amplitude, max_periods)
        cert = Certificate(**{**cert.__dict__, "nonlinear": conf})
    return cert
