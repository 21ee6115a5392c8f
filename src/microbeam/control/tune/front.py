"""The trade-off of robust set size, decay rate and torque: :func:`pareto_front` (docs/tuning.md).

For each scale r of a base uncertainty set, :func:`~microbeam.control.tune.search.tune` maximises
the certified worst-case decay rate over ``r [lo, hi]`` (with the same constraints; these searches
skip the Nelder-Mead polish); every design found is then certified on every set and each set keeps
its best design, so the front is the upper envelope of what the searches found. The points
``(r, worst-case decay, peak torque)`` form the front. The paper's default gains (one-mode design,
:data:`~microbeam.control.gains.DEFAULT_GAINS`) are certified on the same sets, so the figure
(:func:`microbeam.figures.plot_pareto`) shows where they sit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from microbeam.control.tune.objective import TuneObjective
from microbeam.control.tune.scores import nominal_peak_torque
from microbeam.control.tune.search import default_design, tune
from microbeam.control.tune.set_certificate import certify
from microbeam.control.tune.uncertainty import UncertaintySet, parse_uncertainty
from microbeam.errors import ParameterError
from microbeam.model.assembly import HubBeamModel
from microbeam.model.params import TABLE1, Device
from microbeam.model.plant import Plant
from microbeam.model.spec import ModelSpec
from microbeam.progress import progress_bar

__all__ = ["ParetoFront", "pareto_front"]


@dataclass(frozen=True, eq=False)
class ParetoFront:
    """Result of :func:`pareto_front`.

    Attributes
    ----------
    uncertainty : UncertaintySet
        The base set (scale 1).
    scales : numpy.ndarray
        ``(k,)`` scales r of the tuned points.
    decay : numpy.ndarray
        ``(k,)`` certified worst-case decay rates of the tuned gains over ``r`` times the set [1/s].
    peak_torque : numpy.ndarray
        ``(k,)`` peak ``|tau|`` of their nominal nonlinear responses [N m].
    gains : tuple of dict
        The tuned normalised gains of each point.
    default_scales : numpy.ndarray
        ``(m,)`` scales at which the default gains were certified.
    default_decay : numpy.ndarray
        ``(m,)`` their certified worst-case decay rates [1/s] (scale 0: the nominal rate).
    default_peak_torque : float
        Peak ``|tau|`` of the default design's nominal response [N m].
    """

    uncertainty: UncertaintySet
    scales: np.ndarray
    decay: np.ndarray
    peak_torque: np.ndarray
    gains: tuple
    default_scales: np.ndarray
    default_decay: np.ndarray
    default_peak_torque: float

    def to_dict(self) -> dict:
        """JSON-friendly dict."""
        return {
            "set": self.uncertainty.to_dict(),
            "scales": self.scales.tolist(),
            "worst_case_decay_rate_1_s": self.decay.tolist(),
            "peak_torque_N_m": self.peak_torque.tolist(),
            "gains": list(self.gains),
            "defaults": {
                "scales": self.default_scales.tolist(),
                "worst_case_decay_rate_1_s": self.default_decay.tolist(),
                "peak_torque_N_m": self.default_peak_torque,
            },
        }

    def plot(self, axes=None):
        """Draw the front (:func:`microbeam.figures.plot_pareto`).

        Parameters
        ----------
        axes : sequence of matplotlib.axes.Axes, optional
            Two axes (set size vs decay; decay vs torque).

        Returns
        -------
        matplotlib.figure.Figure
            The figure.
        """
        from microbeam.figures import plot_pareto

        return plot_pareto(self, axes)


def pareto_front(
    uncertainty: UncertaintySet | str,
    *,
    device: Device = TABLE1,
    objective: TuneObjective | None = None,
    scales: tuple[float, ...] = (0.25, 0.5, 0.75, 1.0),
    n_modes: int = 1,
    design_modes: int = 1,
    theory: str = "paper",
    plant: ModelSpec | None = None,
    seed: int = 0,
    maxiter: int | None = None,
    popsize: int = 15,
    restarts: int = 1,
    progress: bool = False,
) -> ParetoFront:
    """Tune the gains for each scale of a set and certify the default gains on the same sets.

    Parameters
    ----------
    uncertainty : UncertaintySet or str
        Base set (scale 1), e.g. ``"length=-0.1:0.1"``.
    device : Device
        Nominal device.
    objective : TuneObjective, optional
        Constraints of every point (its ``kind`` must be ``"decay"``; default no constraint).
    scales : tuple of float
        Scales r > 0 of the tuned points.
    n_modes, design_modes : int
        Modes of the plant and of the design (as in :func:`tune`).
    theory : str
        Potential-energy formulation.
    plant : ModelSpec, optional
        The plant's model (as in :func:`tune`; its N and theory replace ``n_modes`` and ``theory``).
    seed : int
        Seed of every search.
    maxiter : int, optional
        Generations per search (default: :func:`tune`'s).
    popsize : int
        Population size multiplier per search.
    restarts : int
        Restarts per search.
    progress : bool
        Show a progress bar.

    Returns
    -------
    ParetoFront
        The tuned points and the default gains' curve.
    """
    unc = uncertainty if isinstance(uncertainty, UncertaintySet) else parse_uncertainty(uncertainty)
    obj = objective or TuneObjective()
    if obj.kind != "decay":
        raise ParameterError(
            f"pareto_front maximises the decay rate at each set size; pass an objective "
            f"of kind 'decay' (got {obj.kind!r}) with the constraints to keep."
        )
    sc = np.array(sorted(float(r) for r in scales))
    if sc.size == 0 or not np.all(np.isfinite(sc)) or sc[0] <= 0 or sc[-1] > unc.max_scale():
        raise ParameterError(
            f"scales = {tuple(scales)!r} must be nonempty, > 0 and <= {unc.max_scale():.3g} "
            f"(relative changes above -1)."
        )
    results = []
    with progress_bar(progress, len(sc) + 2, "tune: Pareto front") as advance:
        for r in sc:
            results.append(
                tune(
                    unc.scaled(r),
                    device=device,
                    objective=obj,
                    n_modes=n_modes,
                    design_modes=design_modes,
                    theory=theory,
                    plant=plant,
                    seed=seed,
                    maxiter=maxiter,
                    popsize=popsize,
                    restarts=restarts,
                    polish=False,
                    confirm=False,
                    compare_defaults=False,
                    proof=False,  # the front reports decay rates of the numerical certificate only
                )
            )
            advance(1)
        # every tuned design certified on every set: a design found for one size may be better at another
        table = np.array(
            [
                [
                    certify(
                        res.controller, res.plant, unc.scaled(r), n_starts=1, confirm=False
                    ).worst_case_decay_rate
                    for res in results
                ]
                for r in sc
            ]
        )
        best = np.argmax(table, axis=1)
        decay = table[np.arange(len(sc)), best]
        torque = [results[j].nominal_peak_torque for j in best]
        gains = [results[j].gains.to_dict() for j in best]
        advance(1)
        model = HubBeamModel.from_device(device, ModelSpec(1, theory if plant is None else plant.theory))
        plant_model = Plant.from_model(model, n_modes) if plant is None else Plant.from_device(device, plant)
        dctrl = default_design(model)
        d_scales = np.linspace(0.0, sc[-1], 21)
        if dctrl is None:  # the paper's gains violate eq. (26) on this device: nothing to compare
            d_decay, d_torque = [float("nan")] * d_scales.size, float("nan")
        else:
            d_decay = [
                certify(
                    dctrl, plant_model, unc.scaled(max(r, 1e-9)), n_grid=41, n_starts=1, confirm=False
                ).worst_case_decay_rate
                for r in d_scales
            ]
            d_torque = nominal_peak_torque(plant_model, dctrl, obj.initial_deflection, obj.torque_periods)
        advance(1)
    return ParetoFront(
        uncertainty=unc,
        scales=sc,
        decay=np.array(decay),
        peak_torque=np.array(torque),
        gains=tuple(gains),
        default_scales=d_scales,
        default_decay=np.array(d_decay),
        default_peak_torque=d_torque,
    )
