"""Outcome codes of every integration, with their labels and messages (one vocabulary).

:class:`Status` is used by the compiled engines (as ``int`` codes inside the kernels),
by :func:`microbeam.simulate.simulate` (dataset attribute ``status``), by the sweep store
(variable ``status``) and by the command line. Each member carries its ``label`` (the
word written to datasets and JSON) and formats its own message, as diffrax's ``RESULTS``
do: ``Status.MAX_STEPS.message(...)`` says what happened and what to do about it.

Two codes exist only in sweeps: :attr:`Status.SKIPPED` (the gains violate eq. 26, the
sample is not integrated) and :attr:`Status.NOT_COMPUTED` (the fill value of a chunk not
committed yet). :attr:`Status.RUNNING` exists only inside the kernels (a lane still
integrating); it is never an outcome, so :meth:`Status.labels` and
:meth:`Status.describe_codes` leave it out.

A result carries its :class:`Status`; the label is the word of a file (JSON, dataset
attribute, Zarr attribute) and :meth:`Status.from_label` reads it back, so code compares
members (``status.success``), never strings.
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np

from microbeam.errors import ConfigError

__all__ = ["RUNNING", "Status"]

class Status(IntEnum):
    """Outcome of an integration; the integer value is what the kernels and stores hold."""

    RUNNING = -3
    """A lane still integrating (inside the kernels only; never an outcome)."""
    NOT_COMPUTED = -2
    """A sweep sample whose chunk has not been committed yet (fill value of the store)."""
    SKIPPED = -1
    """A sweep sample whose gains violate eq. (26): it is not integrated."""
    SUCCESS = 0
    """``t_end`` was reached."""
    DIVERGED = 1
    """``max |y_i|`` exceeded ``bound`` after an accepted step."""
    MAX_STEPS = 2
    """``max_steps`` step attempts were made before ``t_end``."""
    STEP_UNDERFLOW = 3
    """The step size fell below ``1e-14 * max(1, |t|)``."""
    NONFINITE = 4
    """A NaN or inf appeared in the state, its derivative or the error estimate."""
    NOT_CONVERGED = 5
    """``t_end`` was reached but the run did not approach its set point (judged after the run)."""

    @property
    def label(self) -> str:
        """The word written to datasets, stores and JSON (``"success"``, ``"max_steps"``, ...)."""
        return _LABELS[self]

    @property
    def success(self) -> bool:
        """Whether the run reached ``t_end`` (:attr:`SUCCESS`)."""
        return self is Status.SUCCESS

    @property
    def diverged(self) -> bool:
        """Whether the state left the bound or became non-finite."""
        return self in (Status.DIVERGED, Status.NONFINITE)

    @property
    def outcome(self) -> str:
        """The label of a single run: a non-finite state is reported as ``"diverged"``."""
        return "diverged" if self.diverged else self.label

    def message(
        self,
        t_final: float,
        t_end: float,
        *,
        n_accepted: int = 0,
        max_steps: int = 0,
        bound: float = 0.0,
        ymax: float = 0.0,
        initial: bool = False,
    ) -> str:
        """A sentence saying what happened and what to do about it.

        Parameters
        ----------
        t_final, t_end : float
            Time reached and requested end time (nondimensional).
        n_accepted : int
            Accepted steps.
        max_steps : int
            Step budget of the run.
        bound : float
            Divergence bound on ``max |y_i|``.
        ymax : float
            ``max |y_i|`` of the final state.
        initial : bool
            The initial state itself was outside the bound (no step was taken).

        Returns
        -------
        str
            The message.
        """
        if self is Status.SUCCESS:
            return f"Integration reached t_end = {t_end:g} in {n_accepted} accepted steps."
        if self is Status.DIVERGED and initial:
            return (
                f"The initial state is outside the divergence bound: max |y_i| = {ymax:.3g} > "
                f"bound = {bound:g} at s = 0, so no step was taken; start from a smaller state "
                "(the state is nondimensional: deflection in thicknesses h, angle in h/L) or raise "
                "bound."
            )
        if self is Status.DIVERGED:
            return (
                f"The state diverged: max |y_i| = {ymax:.3g} exceeded bound = {bound:g} at "
                f"s = {t_final:.6g} (t_end = {t_end:g}); the closed loop is unstable for these "
                "parameters, so check the gains, or raise bound if such amplitudes are expected."
            )
        if self is Status.MAX_STEPS:
            return (
                f"The maximum number of steps ({max_steps}) was reached before t_end "
                f"(stopped at s = {t_final:.6g} of t_end = {t_end:g}); increase max_steps "
                "or loosen rtol."
            )
        if self is Status.STEP_UNDERFLOW:
            return (
                f"The step size fell below 1e-14 * max(1, |s|) at s = {t_final:.6g} "
                f"(t_end = {t_end:g}); the solution is nearly singular or too stiff for an "
                "explicit method there, so check the parameters, lower bound to stop "
                "a blow-up earlier, or loosen rtol/atol."
            )
        if self is Status.NONFINITE:
            return (
                f"A non-finite value (NaN or inf) appeared at s = {t_final:.6g} (t_end = {t_end:g}); "
                "the state overflowed, so lower bound to catch the divergence earlier and check "
                "the parameters."
            )
        if self is Status.RUNNING:
            return f"Still integrating at s = {t_final:.6g} (t_end = {t_end:g})."
        if self is Status.NOT_CONVERGED:
            return (
                f"The run reached t_end = {t_end:g} but did not approach the set point (its energy "
                "grew, or the torque was saturated most of the time); lower the gains, raise the "
                "torque limit, or lengthen the horizon."
            )
        if self is Status.SKIPPED:
            return "Not integrated: the controller gains violate eq. (26) on the design model."
        return "Not computed yet: resume the sweep to compute it."

    @classmethod
    def outcomes(cls) -> tuple[Status, ...]:
        """Every member a finished run or sample can hold (all but :attr:`RUNNING`)."""
        return tuple(s for s in cls if s is not Status.RUNNING)

    @classmethod
    def labels(cls) -> dict[int, str]:
        """``{code: label}`` of every outcome (for store attributes and legends)."""
        return {int(s): s.label for s in cls.outcomes()}

    @classmethod
    def describe_codes(cls) -> str:
        """One line listing every outcome code and its label (a dataset's ``long_name``)."""
        return ", ".join(f"{int(s)} {s.label}" for s in cls.outcomes())

    @classmethod
    def from_label(cls, label: str | Status) -> Status:
        """The member a file's word names: its :attr:`label` or its :attr:`outcome`.

        ``"diverged"`` reads as :attr:`DIVERGED` (a single run's outcome folds
        :attr:`NONFINITE` into it). A :class:`Status` is returned as is.

        Parameters
        ----------
        label : str or Status
            The word read from a dataset attribute, JSON file or store.

        Returns
        -------
        Status
            The member.
        """
        if isinstance(label, Status):
            return label
        try:
            return _BY_LABEL[label]
        except (KeyError, TypeError):
            raise ConfigError(
                f"Unknown status label {label!r}; valid labels are {', '.join(_BY_LABEL)}."
            ) from None

    @classmethod
    def of(cls, dataset: object) -> Status:
        """The status of a run's dataset (its ``status`` attribute, a label at the file boundary).

        Parameters
        ----------
        dataset : xarray.Dataset
            A dataset of :func:`microbeam.simulate.simulate` or of a hybrid run.

        Returns
        -------
        Status
            The member its ``status`` attribute names.
        """
        return cls.from_label(dataset.attrs["status"])

    @staticmethod
    def diverged_mask(codes: np.ndarray) -> np.ndarray:
        """Elementwise :attr:`diverged` of an array of codes.

        Parameters
        ----------
        codes : array_like of int
            Status codes.

        Returns
        -------
        numpy.ndarray
            Boolean mask: DIVERGED or NONFINITE.
        """
        codes = np.asarray(codes)
        return (codes == Status.DIVERGED) | (codes == Status.NONFINITE)


_LABELS = {
    Status.RUNNING: "running",
    Status.NOT_COMPUTED: "not_computed",
    Status.SKIPPED: "skipped_invalid_gains",
    Status.SUCCESS: "success",
    Status.DIVERGED: "diverged",
    Status.MAX_STEPS: "max_steps",
    Status.STEP_UNDERFLOW: "step_underflow",
    Status.NONFINITE: "nonfinite",
    Status.NOT_CONVERGED: "not_converged",
}
_BY_LABEL = {label: status for status, label in _LABELS.items()}

#: Code of a lane that is still integrating (the kernels compare plain ints).
RUNNING = int(Status.RUNNING)
