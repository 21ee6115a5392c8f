"""Hardware constraints on a tuned design and the honesty of the search (docs/tuning.md, "Hardware").

:func:`hardware_constraints` checks the final design against the constraints of
:class:`~microbeam.control.tune.objective.TuneObjective` that a device imposes beyond the torque
limit (which the search itself penalises): the disk and delay margins at the plant input
(:func:`~microbeam.control.margins.stability_margins`, continuous, on the plant of the certificate)
and the minimum stable sample rate with the computation delay
(:func:`~microbeam.implement.rates.min_sample_rate`) against the sample-rate budget. They are
checked on the result, not enforced during the search: a result that misses one is reported
infeasible.

:func:`search_convergence` says whether differential evolution converged: every restart stopped by
its own tolerance (not the iteration limit) and the restarts' objective values agree within
:data:`RESTART_TOLERANCE`. Otherwise the gains are the *best found, not a proven optimum*, with the
restarts' spread. :func:`certified_on` states the model the certificate holds for.
"""

from __future__ import annotations

import math

from microbeam.closed_loop import Controller
from microbeam.control.tune.objective import TuneObjective
from microbeam.model.plant import Plant

__all__ = ["RESTART_TOLERANCE", "certified_on", "hardware_constraints", "search_convergence"]

#: Restarts agree when their objective values differ by at most this times ``max(1, |best|)``.
RESTART_TOLERANCE = 1e-3


def hardware_constraints(obj: TuneObjective, plant: Plant, controller: Controller) -> dict:
    """The margin and sample-rate constraints of ``obj`` on one design, with values and verdicts.

    Parameters
    ----------
    obj : TuneObjective
        Its ``min_disk_margin``, ``min_delay_margin``, ``max_sample_rate`` (with ``delay_samples``).
    plant : Plant
        The plant of the certificate (all its modes).
    controller : Controller
        The design.

    Returns
    -------
    dict
        ``{name: {"limit", "value", "holds"}}`` for each constraint given (empty when none).
    """
    out: dict = {}
    if obj.min_disk_margin is None and obj.min_delay_margin is None and obj.max_sample_rate is None:
        return out
    from microbeam.control.margins import stability_margins

    def item(name: str, limit: float, value: float, upper: bool) -> None:
        ok = math.isfinite(value) and (value <= limit if upper else value >= limit)
        out[name] = {"limit": limit, "value": value if math.isfinite(value) else None, "holds": bool(ok)}

    if obj.min_disk_margin is not None or obj.min_delay_margin is not None:
        m = stability_margins(plant, controller)
        if obj.min_disk_margin is not None:
            item("min_disk_margin", obj.min_disk_margin, float(m.disk_margin), False)
        if obj.min_delay_margin is not None:
            item("min_delay_margin", obj.min_delay_margin, float(m.delay_margin_s), False)
    if obj.max_sample_rate is not None:
        from microbeam.implement.implementation import Implementation
        from microbeam.implement.rates import min_sample_rate

        impl = Implementation(rate_hz=obj.max_sample_rate, delay_samples=obj.delay_samples)
        rate = min_sample_rate(plant, controller, impl).rate_hz
        item("max_sample_rate", obj.max_sample_rate, math.inf if rate is None else float(rate), True)
    return out


def search_convergence(values: list[float], stopped_at_limit: list[bool]) -> dict:
    """Whether the restarts of the search converged (module docstring).

    Parameters
    ----------
    values : list of float
        Objective value of each restart (smaller is better).
    stopped_at_limit : list of bool
        Whether each restart stopped at its iteration limit.

    Returns
    -------
    dict
        ``converged`` (bool), ``restart_spread`` (max - min of the values), ``restarts_at_limit``
        and ``optimality``: a sentence saying what the result is.
    """
    best = min(values)
    spread = float(max(values) - best)
    at_limit = int(sum(bool(s) for s in stopped_at_limit))
    agree = spread <= RESTART_TOLERANCE * max(1.0, abs(best))
    converged = agree and at_limit == 0
    if converged:
        text = (f"converged: every restart met its tolerance and the {len(values)} restarts agree within "
                f"{spread:.3g} (tolerance {RESTART_TOLERANCE:g} x max(1, |best|))")
    else:
        why = []
        if at_limit:
            why.append(f"differential evolution stopped at its iteration limit in {at_limit} of "
                       f"{len(values)} restarts")
        if not agree:
            why.append(f"the restarts disagree (objective values {', '.join(f'{v:.4g}' for v in values)}, "
                       f"spread {spread:.3g})")
        text = "best found, not a proven optimum: " + "; ".join(why)
    return {"converged": converged, "restart_spread": spread, "restarts_at_limit": at_limit,
            "optimality": text}


def certified_on(plant: Plant, sampled: dict | None = None) -> dict:
    """The model a tuning certificate holds for (linearised, the plant's modes, continuous or sampled).

    Parameters
    ----------
    plant : Plant
        The plant of the certificate.
    sampled : dict, optional
        The sampled certificate (:func:`~microbeam.control.tune.sampled.sampled_certificate`): its
        rate and delay; None: the continuous loop.

    Returns
    -------
    dict
        ``n_modes``, ``kinetics``, ``nonlinearity``, ``sample_rate_hz`` (None: continuous),
        ``delay_s`` and a ``note`` when the plant has one mode only.
    """
    m = plant.model
    note = None
    if plant.n_modes == 1:
        note = ("the certificate holds for the one-mode model only; higher beam modes are not in it "
                "(certify with --modes N on the plant the controller will drive)")
    rate, delay = (None, None) if sampled is None else (sampled["sample_rate_hz"], sampled["delay_s"])
    return {"n_modes": plant.n_modes, "kinetics": m.kinetics, "nonlinearity": m.nonlinearity,
            "linearised": True, "sample_rate_hz": rate, "delay_s": delay, "note": note}
