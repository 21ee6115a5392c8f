"""Branch and bound over a box of relative parameter changes: proved, counterexample or undecided.

Each sub-box is enclosed in ball arithmetic (:class:`~microbeam.certify.loop.BoxLoop`, with the
mean-value form of :mod:`~microbeam.certify.dual`; sampled loops by :mod:`~microbeam.certify.sampled`).
Stability on the sub-box is proved by isolated Gershgorin discs of the near-diagonalised matrix
(:mod:`~microbeam.certify.spectrum`) or, for the continuous loop, by the Routh first column of
its characteristic polynomial (:mod:`~microbeam.certify.polynomials`) certainly positive. A
sub-box that is not proved has its centre checked: when the loop there is unstable both in
floating point (the package's own :func:`microbeam.closed_loop.linearize`, or the spectral
radius of :func:`microbeam.implement.loop.digital_loop`) and in ball arithmetic (a Routh column
certainly nonzero with a certainly negative entry), that point is a counterexample and the search
stops. Otherwise the sub-box is bisected along its widest relative side, down to ``max_depth``
bisections; what is left is *undecided*, reported with its total volume relative to the box.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from microbeam.batch import inverse
from microbeam.certify.loop import BoxLoop
from microbeam.certify.polynomials import bilinear, charpoly, routh_column
from microbeam.certify.sampled import sampled_closed
from microbeam.certify.spectrum import gershgorin_stable
from microbeam.closed_loop import Controller, linearize
from microbeam.control.tune.uncertainty import UncertaintySet, parse_uncertainty
from microbeam.errors import ParameterError
from microbeam.implement.implementation import Implementation
from microbeam.implement.loop import digital_loop
from microbeam.model.assembly import HubBeamModel
from microbeam.model.plant import Plant, as_plant, check_uncertain_parameter

__all__ = ["ROUTH_MAX_ORDER", "VERDICTS", "Certificate", "SubBox", "branch_and_bound", "certify"]

#: Largest closed-loop order whose Routh column is tried after the Gershgorin discs (two modes).
ROUTH_MAX_ORDER = 6

#: The three outcomes, in the order of their exit statuses (0, 3, 4).
VERDICTS = ("proved", "counterexample", "undecided")


@dataclass(frozen=True)
class SubBox:
    """One leaf of the search.

    Attributes
    ----------
    lo, hi : tuple of float
        Corners [-].
    verdict : str
        ``"proved"``, ``"unstable"`` (its centre is the counterexample) or ``"undecided"``.
    """

    lo: tuple[float, ...]
    hi: tuple[float, ...]
    verdict: str


@dataclass(frozen=True)
class Certificate:
    """Result of :func:`certify`.

    Attributes
    ----------
    verdict : str
        One of :data:`VERDICTS`.
    uncertainty : UncertaintySet
        The box.
    boxes : tuple of SubBox
        The leaves (proved, undecided, and the counterexample's box).
    counterexample : dict or None
        ``{name: delta}`` of an unstable point (with ``max_real_s`` [1/s] in floating point).
    undecided_volume : float
        Total volume of the undecided leaves relative to the box [-].
    evaluations : int
        Sub-boxes enclosed.
    seconds : float
        Wall time of the search [s] (informative).
    """

    verdict: str
    uncertainty: UncertaintySet
    boxes: tuple[SubBox, ...] = field(repr=False)
    counterexample: dict | None
    undecided_volume: float
    evaluations: int
    seconds: float

    def to_dict(self) -> dict:
        """JSON-friendly summary (every leaf included)."""
        u = self.uncertainty
        return {
            "verdict": self.verdict,
            "uncertainty": {n: [a, b] for n, a, b in zip(u.names, u.lo, u.hi, strict=True)},
            "counterexample": self.counterexample,
            "undecided_volume": self.undecided_volume,
            "evaluations": self.evaluations,
            "seconds": self.seconds,
            "boxes": [{"lo": list(b.lo), "hi": list(b.hi), "verdict": b.verdict} for b in self.boxes],
        }


def _signs(col: list) -> str:
    """``"stable"`` (all > 0), ``"unstable"`` (all nonzero, one < 0) or ``"unknown"``, on balls."""
    vals = [getattr(c, "value", c) for c in col]
    if all(v > 0 for v in vals):
        return "stable"
    if all((v > 0) or (v < 0) for v in vals):
        return "unstable"
    return "unknown"


@dataclass(frozen=True)
class _Sampling:
    period_s: float
    d: int
    theta: float


def _matrix(loop: BoxLoop, centre: tuple, half: tuple, sampling: _Sampling | None, derivatives: bool):
    if sampling is None:
        return loop.closed(centre, half, derivatives=derivatives)
    return sampled_closed(loop, centre, half, sampling.period_s, sampling.d, sampling.theta,
                          derivatives=derivatives)


def _routh(a, sampling: _Sampling | None) -> str:
    try:
        c = charpoly(a)
        return _signs(routh_column(c if sampling is None else bilinear(c)))
    except ZeroDivisionError:
        return "unknown"


def _cayley_routh(f) -> str:
    """Routh column of ``S = (F - I)(F + I)^-1`` (Cayley): S is Hurwitz if and only if F is Schur."""
    n = f.shape[-1]
    eye = np.eye(n, dtype=object)
    try:
        return _signs(routh_column(charpoly((f - eye) @ inverse(f + eye))))
    except ZeroDivisionError:
        return "unknown"


def _proved(loop: BoxLoop, centre: tuple, half: tuple, sampling: _Sampling | None) -> bool:
    """Gershgorin discs after a similarity (spectrum), then the Routh column (continuous only)."""
    try:
        a = _matrix(loop, centre, half, sampling, True)
    except ZeroDivisionError:  # a pivot of the mass matrix or of V^-1 not decided on this box
        return False
    if gershgorin_stable(a, half, discrete=sampling is not None):
        return True
    # the Routh column of an order-n polynomial costs O(n^4) Dual products: kept to small loops
    if a.shape[-1] > ROUTH_MAX_ORDER:
        return False
    return (_routh(a, None) if sampling is None else _cayley_routh(a)) == "stable"


def certify(
    plant: Plant | HubBeamModel,
    controller: Controller,
    uncertainty: UncertaintySet | str,
    *,
    sample_rate_hz: float | None = None,
    delay_s: float = 0.0,
    max_depth: int = 24,
    max_boxes: int = 200000,
) -> Certificate:
    """Prove Hurwitz stability of the linearised loop on every point of a box, or refute it.

    Parameters
    ----------
    plant : Plant or HubBeamModel
        The nominal plant (any mode count, theory and kinetics of the package).
    controller : Controller
        Any controller of :mod:`microbeam.control` (paper or tuned CL, N-mode CL, LQR), fixed.
    uncertainty : UncertaintySet or str
        The box of relative changes (eq. 28), e.g. ``"length=-0.07:0.5"``.
    sample_rate_hz : float, optional
        Sample rate f_s [Hz] of a digital implementation: prove Schur stability of the exact ZOH
        discretisation with the computation delay (:mod:`~microbeam.certify.sampled`) instead
        of Hurwitz stability of the continuous loop.
    delay_s : float
        Computation delay tau_d [s] (with ``sample_rate_hz``; whole and fractional samples).
    max_depth : int
        Most bisections of one sub-box (>= 1).
    max_boxes : int
        Most sub-boxes enclosed (>= 1).

    Returns
    -------
    Certificate
        ``proved`` on the whole box, a ``counterexample``, or the ``undecided`` sub-boxes.
    """
    u = parse_uncertainty(uncertainty) if isinstance(uncertainty, str) else uncertainty
    if not isinstance(u, UncertaintySet):
        raise ParameterError(f"uncertainty must be an UncertaintySet or a string such as "
                             f"'length=-0.1:0.1', got {type(uncertainty).__name__}.")
    for name, value in (("max_depth", max_depth), ("max_boxes", max_boxes)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ParameterError(f"{name} = {value!r} must be a whole number >= 1.")
    sampling = None
    if sample_rate_hz is not None:
        impl = Implementation(rate_hz=sample_rate_hz, delay_seconds=delay_s)
        sampling = _Sampling(impl.period_s, *impl.whole_and_fraction)
    elif delay_s:
        raise ParameterError(f"delay_s = {delay_s!r} needs a sample rate (sample_rate_hz, --fs).")
    p = as_plant(plant)
    if p.batch_shape:
        raise ParameterError(f"plant is a batch of {p.batch_shape} plants; certify one nominal plant.")
    for name in u.names:  # a change that cannot change the plant (e.g. of an undamped device's zeta)
        check_uncertain_parameter(name, p.model)
    t0 = time.perf_counter()
    loop = BoxLoop.build(p, controller, u.names)
    return branch_and_bound(
        u,
        lambda centre, half: _proved(loop, centre, half, sampling),
        lambda centre: _counterexample(p, controller, loop, u.names, centre, sampling),
        max_depth=max_depth, max_boxes=max_boxes, started=t0,
    )


def branch_and_bound(
    u: UncertaintySet,
    prove: Callable[[tuple, tuple], bool],
    refute: Callable[[tuple], dict | None],
    *,
    max_depth: int,
    max_boxes: int,
    started: float | None = None,
) -> Certificate:
    """Bisect the box until every leaf is proved, a counterexample is found or the budget is spent.

    Parameters
    ----------
    u : UncertaintySet
        The box.
    prove : callable
        ``prove(centre, half_widths) -> bool``: True only when stability is proved on the sub-box.
    refute : callable
        ``refute(point) -> dict or None``: a confirmed counterexample at the point, or None.
    max_depth, max_boxes : int
        Most bisections of one sub-box, most sub-boxes enclosed.
    started : float, optional
        ``time.perf_counter()`` at the start of the work (default: now).

    Returns
    -------
    Certificate
        The verdict and the leaves.
    """
    t0 = time.perf_counter() if started is None else started
    width0 = np.subtract(u.hi, u.lo)
    leaves: list[SubBox] = []
    queue = deque([(np.array(u.lo, dtype=float), np.array(u.hi, dtype=float), 0)])
    evaluations = 0
    counter = None
    while queue:
        lo, hi = queue[0][0], queue[0][1]
        depth = queue.popleft()[2]
        centre, half = tuple((lo + hi) / 2), tuple((hi - lo) / 2)
        evaluations += 1
        if prove(centre, half):
            leaves.append(SubBox(tuple(lo), tuple(hi), "proved"))
            continue
        counter = refute(centre)
        if counter is not None:
            leaves.append(SubBox(tuple(lo), tuple(hi), "unstable"))
            break
        if depth >= max_depth or evaluations + len(queue) >= max_boxes:
            leaves.append(SubBox(tuple(lo), tuple(hi), "undecided"))
            continue
        k = int(np.argmax((hi - lo) / width0))
        mid = (lo[k] + hi[k]) / 2
        left_hi, right_lo = hi.copy(), lo.copy()
        left_hi[k], right_lo[k] = mid, mid
        queue.extend([(lo, left_hi, depth + 1), (right_lo, hi, depth + 1)])
    leaves.extend(SubBox(tuple(a), tuple(b), "undecided") for a, b, _ in queue)  # left by a counterexample
    vol = float(np.prod(width0))
    undecided = sum(float(np.prod(np.subtract(b.hi, b.lo))) for b in leaves if b.verdict == "undecided")
    if counter is not None:
        verdict = "counterexample"
    else:
        verdict = "undecided" if undecided > 0 else "proved"
    return Certificate(verdict=verdict, uncertainty=u, boxes=tuple(leaves), counterexample=counter,
                       undecided_volume=undecided / vol, evaluations=evaluations,
                       seconds=time.perf_counter() - t0)


def _counterexample(plant: Plant, controller: Controller, loop: BoxLoop, names: tuple,
                    point: tuple, sampling: _Sampling | None) -> dict | None:
    """``{name: delta, measure: ...}`` when ``point`` is unstable in floats and in balls."""
    at = plant.with_changes(dict(zip(names, point, strict=True)))
    if sampling is None:
        measure, value = "max_real_s", float(linearize(at, controller).max_real)
        unstable = value > 0
    else:
        impl = Implementation(rate_hz=1.0 / sampling.period_s, delay_samples=sampling.d + sampling.theta)
        measure, value = "spectral_radius", float(digital_loop(at, controller, impl).spectral_radius)
        unstable = value > 1
    if not unstable:
        return None
    zero = tuple(0.0 for _ in point)
    try:
        verdict = _routh(_matrix(loop, point, zero, sampling, False), sampling)
    except ZeroDivisionError:
        return None
    if verdict != "unstable":
        return None
    return {**{n: float(x) for n, x in zip(names, point, strict=True)}, measure: value}
