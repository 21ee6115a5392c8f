"""What the gain tuning optimises: gain spaces, objectives and the batched evaluation of candidates.

A candidate is a vector of normalised gains (:class:`~microbeam.control.tune.space.GainSpace`).
:meth:`TuneProblem.evaluate` takes a batch of P
candidates and S points of an :class:`~microbeam.control.tune.uncertainty.UncertaintySet` and returns,
for every pair, the decay rate ``-max Re(lambda)`` and the smallest damping ratio of the
linearised closed loop, through the package's one physics path: the S perturbed plants come from
:meth:`Plant.with_changes`, are repeated P times with :meth:`Plant.take`, and
:func:`microbeam.closed_loop.linearize` solves all ``P S`` eigenvalue problems at once. Gains
that violate eq. (26) (or its N-mode form) are not designed. Peak torques come from the
lane-batched nonlinear engine (:func:`microbeam.integrate.integrate_batch`).
:class:`TuneObjective` turns these numbers into the scalar the search minimises (docs/tuning.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from microbeam.closed_loop import linearize, nondim_system
from microbeam.control.tune.goal import OBJECTIVES, TuneObjective, torque_samples
from microbeam.control.tune.sampled import SampledPoints, sampled_decay, sampled_points, sampled_torque_peak
from microbeam.control.tune.space import GainSpace
from microbeam.control.tune.uncertainty import UncertaintySet
from microbeam.errors import ParameterError
from microbeam.integrate import integrate_batch
from microbeam.model.assembly import HubBeamModel
from microbeam.model.plant import Plant, check_uncertain_parameter
from microbeam.simulate import initial_state

__all__ = [
    "OBJECTIVES",
    "CandidateBatch",
    "TuneObjective",
    "TuneProblem",
    "torque_samples",
]

#: Objective values: feasible designs lie in (-CLIP, CLIP); constraint violations above.
CLIP, CONSTRAINT_BASE, INVALID_BASE = 19.0, 20.0, 40.0


@dataclass(frozen=True, eq=False)
class CandidateBatch:
    """Evaluation of P candidates at S points (arrays; NaN where a candidate is invalid).

    Attributes
    ----------
    valid : numpy.ndarray
        ``(P,)`` eq. (26) (or its N-mode form) holds.
    condition_margin : numpy.ndarray
        ``(P,)`` smallest condition margin [-].
    decay : numpy.ndarray
        ``(P, S)`` ``-max Re(lambda)`` [1/s].
    damping : numpy.ndarray
        ``(P, S)`` smallest damping ratio [-].
    peak_torque : numpy.ndarray or None
        ``(P,)`` peak ``|tau|`` of the nominal nonlinear response [N m] (inf if it failed).
    feedback_gain : numpy.ndarray or None
        ``(P,)`` largest nondimensional feedback gain on the nominal plant.
    n_linearised : int
        Closed loops linearised (valid candidates times points).
    """

    valid: np.ndarray
    condition_margin: np.ndarray
    decay: np.ndarray
    damping: np.ndarray
    peak_torque: np.ndarray | None = None
    feedback_gain: np.ndarray | None = None
    n_linearised: int = 0


@dataclass(frozen=True, eq=False)
class TuneProblem:
    """A design model, the nominal plant, the uncertainty set, the gain space and the objective.

    Attributes
    ----------
    model : HubBeamModel
        Design model (1 mode for the paper's family, K modes for the N-mode family).
    plant : Plant
        Nominal plant (N >= K modes).
    uncertainty : UncertaintySet
        The set of relative changes.
    space : GainSpace
        The searched gains.
    objective : TuneObjective
        What is optimised.
    """

    model: HubBeamModel
    plant: Plant
    uncertainty: UncertaintySet
    space: GainSpace
    objective: TuneObjective

    def __post_init__(self) -> None:
        for name in self.uncertainty.names:
            check_uncertain_parameter(name, self.plant.model)
        if self.space.family == "paper" and self.model.n_modes != 1:
            raise ParameterError(
                f"The paper's gain family is designed on one mode; the design model has "
                f"{self.model.n_modes}: use --design-modes 1, or the N-mode family."
            )
        object.__setattr__(self, "_sampled", {})
        if self.plant.n_modes < self.model.n_modes:
            raise ParameterError(
                f"--modes {self.plant.n_modes} is smaller than --design-modes "
                f"{self.model.n_modes}; the plant needs at least the design's modes."
            )

    def plants_at(self, points: np.ndarray) -> Plant:
        """The perturbed plants of the points (eq. 28).

        Parameters
        ----------
        points : numpy.ndarray
            ``(S, d)`` relative changes.

        Returns
        -------
        Plant
            A batch of S plants.
        """
        return self.plant.with_changes(self.uncertainty.changes(points))

    def evaluate(self, x: np.ndarray, points: np.ndarray, plants: Plant | None = None) -> CandidateBatch:
        """Evaluate P candidates ``x (P, d)`` at S points ``(S, d)`` (see the module docstring).

        Parameters
        ----------
        x : numpy.ndarray
            ``(P, d)`` search vectors.
        points : numpy.ndarray
            ``(S, d)`` relative changes.
        plants : Plant, optional
            :meth:`plants_at` of ``points`` (passed to avoid rebuilding it).

        Returns
        -------
        CandidateBatch
            The decay rates, damping ratios and constraint values.
        """
        x = np.atleast_2d(np.asarray(x, dtype=float))
        n_c, n_s = x.shape[0], len(points)
        plants = self.plants_at(points) if plants is None else plants
        chk = self.space.check(self.model, self.space.to_gains(x))
        valid = np.broadcast_to(np.asarray(chk.valid), (n_c,)).copy()
        margins = np.min(
            np.stack([np.broadcast_to(np.asarray(c.margin, dtype=float), (n_c,)) for c in chk.conditions]),
            axis=0,
        )
        decay = np.full((n_c, n_s), np.nan)
        damping = np.full((n_c, n_s), np.nan)
        torque = np.full(n_c, np.inf) if self.objective.max_peak_torque is not None else None
        gain = np.full(n_c, np.inf) if self.objective.max_feedback_gain is not None else None
        ok = np.flatnonzero(valid)
        if ok.size:
            ctrl = self.space.design(self.model, self.space.to_gains(np.repeat(x[ok], n_s, axis=0)))
            lanes = plants.take(np.tile(np.arange(n_s), ok.size)) if plants.batch_shape else plants
            lin = linearize(lanes, ctrl)
            ev = lin.eigenvalues.reshape(ok.size, n_s, -1)
            decay[ok] = -ev.real.max(axis=-1)
            with np.errstate(invalid="ignore", divide="ignore"):
                damping[ok] = np.nan_to_num(np.min(-ev.real / np.abs(ev), axis=-1), nan=0.0)
            nominal = self.space.design(self.model, self.space.to_gains(x[ok]))
            one = self.space.design(self.model, self.space.to_gains(x[ok[0]]))  # the family's set point
            if self.objective.sample_rate_hz is not None:
                a_nd = np.asarray(lin.state_matrix_nondim)
                decay[ok] = sampled_decay(self.sampled_at(points, plants, one),
                                          a_nd.reshape(ok.size, n_s, *a_nd.shape[-2:]))
            if torque is not None or gain is not None:
                t_ok, g_ok = self.nominal_response(nominal, one)
                if torque is not None:
                    torque[ok] = t_ok
                if gain is not None:
                    gain[ok] = g_ok
        return CandidateBatch(
            valid=valid,
            condition_margin=margins,
            decay=decay,
            damping=damping,
            peak_torque=torque,
            feedback_gain=gain,
            n_linearised=int(ok.size * n_s),
        )

    def sampled_at(self, points: np.ndarray, plants: Plant, controller) -> SampledPoints:
        """The sampled plants of the points at ``objective.sample_rate_hz`` (built once per points).

        Parameters
        ----------
        points : numpy.ndarray
            ``(S, d)`` relative changes.
        plants : Plant
            Their plants (:meth:`plants_at`).
        controller : controller
            Any design of the family (its set point).

        Returns
        -------
        SampledPoints
            The S sampled open-loop plants.
        """
        key = (np.asarray(points, dtype=float).tobytes(), np.shape(points))
        if key not in self._sampled:
            o = self.objective
            self._sampled[key] = sampled_points(plants, controller, o.sample_rate_hz, o.delay_samples,
                                                initial_deflection=o.initial_deflection,
                                                torque_periods=o.torque_periods)
        return self._sampled[key]

    def nominal_response(self, controllers, one=None) -> tuple[np.ndarray, np.ndarray]:
        """Peak torque [N m] of the nominal nonlinear response and largest nondimensional gain.

        Parameters
        ----------
        controllers : controller
            A batch of P controllers designed on :attr:`model`.
        one : controller, optional
            One design of the family (its set point fixes the sampled plant; default the first
            of ``controllers`` when they are not a batch).

        Returns
        -------
        tuple of numpy.ndarray
            ``(peak |tau| (P,), max |kq|, |kv| (P,))``; the peak is inf where the run failed. With
            ``objective.sample_rate_hz`` the peak is that of the law's commanded samples (its cubic
            term included) on the sampled linearised plant
            (:func:`~microbeam.control.tune.sampled.sampled_torque_peak`). The
            peak is taken over :func:`torque_samples` equally spaced samples (dense output of the
            lane-batched engine), with the law's own torque (:meth:`FeedbackLaw.torque`, a general
            cubic term included): the samples :func:`~microbeam.control.tune.scores.nominal_peak_torque`
            takes from :func:`microbeam.simulate.simulate`, so both give the same number.
        """
        law = controllers.feedback_law(self.plant.n_modes)
        loop = nondim_system(self.plant, law)
        sysm = loop.system
        gain = np.maximum(
            np.max(np.abs(np.atleast_2d(sysm.kq)), axis=-1), np.max(np.abs(np.atleast_2d(sysm.kv)), axis=-1)
        )
        if self.objective.max_peak_torque is None:
            return np.full(gain.shape, np.nan), gain
        o = self.objective
        if o.sample_rate_hz is not None:  # the commanded samples of the sampled linearised loop
            nominal = np.zeros((1, self.uncertainty.dimension))
            sp = self.sampled_at(nominal, self.plant, controllers if one is None else one)
            a_nd = np.asarray(linearize(self.plant, controllers).state_matrix_nondim)
            cubic = (np.asarray(sysm.cm), np.asarray(sysm.kc))
            return sampled_torque_peak(sp, a_nd.reshape(-1, *a_nd.shape[-2:]), cubic), gain
        y0 = loop.scales.to_nondim(initial_state(self.plant, o.initial_deflection))
        s_end = 2.0 * math.pi * o.torque_periods
        summ = integrate_batch(
            sysm, y0, s_end, t_coarse=np.linspace(0.0, s_end, torque_samples(o.torque_periods))
        )
        x = loop.scales.to_si(summ.y_coarse)  # (P, k, 2n)
        n = self.plant.model.n_dof
        tau = law.torque(np.moveaxis(x[..., :n], 1, 0), np.moveaxis(x[..., n:], 1, 0))  # (k, P)
        peak = np.where(summ.success, np.max(np.abs(tau), axis=0), np.inf)
        return peak, gain

    def constraint_violation(self, batch: CandidateBatch, worst_damping: np.ndarray) -> np.ndarray:
        """Sum of the normalised violations of the optional constraints (0: feasible).

        Parameters
        ----------
        batch : CandidateBatch
            The evaluated candidates.
        worst_damping : numpy.ndarray
            ``(P,)`` smallest damping ratio of each candidate over the points.

        Returns
        -------
        numpy.ndarray
            ``(P,)`` violations [-].
        """
        o = self.objective
        v = np.zeros(batch.valid.shape)
        if o.min_condition_margin is not None:
            v += np.clip(1.0 - batch.condition_margin / o.min_condition_margin, 0.0, None)
        if o.max_peak_torque is not None:
            v += np.clip(np.nan_to_num(batch.peak_torque / o.max_peak_torque, posinf=1e3) - 1.0, 0.0, None)
        if o.max_feedback_gain is not None:
            v += np.clip(
                np.nan_to_num(batch.feedback_gain / o.max_feedback_gain, posinf=1e3) - 1.0, 0.0, None
            )
        if o.min_damping_ratio is not None and o.kind == "decay":
            v += np.clip(1.0 - np.nan_to_num(worst_damping) / o.min_damping_ratio, 0.0, None)
        return v

    def penalised(self, batch: CandidateBatch, value: np.ndarray, worst_damping: np.ndarray) -> np.ndarray:
        """Objective values: ``value`` clipped to (-CLIP, CLIP) where feasible, larger otherwise.

        A candidate that violates a constraint scores ``CONSTRAINT_BASE`` plus its violation,
        one that violates eq. (26) ``INVALID_BASE`` plus its (negative) condition margin, so every
        feasible candidate beats every infeasible one and the search is guided back.

        Parameters
        ----------
        batch : CandidateBatch
            The evaluated candidates.
        value : numpy.ndarray
            ``(P,)`` objective values of the feasible ones (smaller is better).
        worst_damping : numpy.ndarray
            ``(P,)`` smallest damping ratio over the points.

        Returns
        -------
        numpy.ndarray
            ``(P,)`` values the search minimises.
        """
        viol = self.constraint_violation(batch, worst_damping)
        out = np.clip(np.nan_to_num(value, nan=CLIP), -CLIP, CLIP)
        out = np.where(viol > 0, CONSTRAINT_BASE + np.clip(viol, 0.0, CLIP), out)
        bad = INVALID_BASE + np.clip(np.nan_to_num(-batch.condition_margin, nan=10.0), 0.0, 10.0)
        return np.where(batch.valid, out, bad)
