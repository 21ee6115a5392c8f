"""What the tuning asks for: the objective and its constraints (:class:`TuneObjective`, docs/tuning.md)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from microbeam.errors import ParameterError

__all__ = ["OBJECTIVES", "TuneObjective", "torque_samples"]

#: The objectives of :func:`microbeam.control.tune.search.tune`.
OBJECTIVES: tuple[str, ...] = ("decay", "size")



def torque_samples(periods: float) -> int:
    """Samples of the peak-torque response: 100 per period of the first locked mode, plus one.

    Parameters
    ----------
    periods : float
        Horizon in periods.

    Returns
    -------
    int
        The number of equally spaced samples on ``[0, horizon]``.
    """
    return round(100 * periods) + 1


def _optional_positive(name: str, value: float | None, *, allow_zero: bool = False) -> float | None:
    if value is None:
        return None
    v = float(value)
    if not (math.isfinite(v) and (v >= 0 if allow_zero else v > 0)):
        raise ParameterError(f"{name} = {value!r} must be a finite number {'>= 0' if allow_zero else '> 0'}.")
    return v


@dataclass(frozen=True)
class TuneObjective:
    """The objective and constraints of the tuning (docs/tuning.md).

    Parameters
    ----------
    kind : str
        ``"decay"``: maximise the worst-case decay rate ``-max Re(lambda)`` over the set;
        ``"size"``: maximise the scale r of the set ``r [lo, hi]`` on which the decay rate stays
        >= ``min_decay``.
    min_decay : float, optional
        Required decay rate [1/s] (needed by ``"size"``; a constraint for ``"decay"``).
    min_condition_margin : float, optional
        Smallest margin of eqs. (22)-(26) (:class:`Condition.margin`, 1 for M-hat = M) [-].
    max_peak_torque : float, optional
        Largest ``|tau|`` [N m] of the nonlinear response of the nominal plant from
        ``initial_deflection``.
    initial_deflection : float
        First modal coordinate q_1(0) [m] of that response (the paper's 1e-7 m).
    torque_periods : float
        Horizon of that response, in periods of the first locked mode.
    min_damping_ratio : float, optional
        Smallest damping ratio ``-Re(lambda) / |lambda|`` over the set [-].
    max_feedback_gain : float, optional
        Largest nondimensional feedback gain ``max |kq|, |kv|`` on the nominal plant (units of
        :class:`~microbeam.scaling.Scales`) [-].
    min_disk_margin : float, optional
        Smallest balanced disk margin at the plant input [-] (checked on the result,
        :mod:`microbeam.control.tune.hardware`).
    min_delay_margin : float, optional
        Smallest delay margin at the plant input [s] (checked on the result).
    max_sample_rate : float, optional
        Sample-rate budget [Hz]: the minimum stable sample rate with ``delay_samples`` must not
        exceed it (checked on the result).
    delay_samples : float
        Computation delay [samples] of that minimum rate, and of ``sample_rate_hz`` (>= 0).
    sample_rate_hz : float, optional
        The rate [Hz] the design will run at. When given, the search scores every candidate on
        the sampled loop at this rate with ``delay_samples`` (decay ``-f_s ln rho``, peak torque
        of the commanded samples: :mod:`microbeam.control.tune.sampled`), not on the continuous
        loop.
    """

    kind: str = "decay"
    min_decay: float | None = None
    min_condition_margin: float | None = None
    max_peak_torque: float | None = None
    initial_deflection: float = 1e-7
    torque_periods: float = 3.0
    min_damping_ratio: float | None = None
    max_feedback_gain: float | None = None
    min_disk_margin: float | None = None
    min_delay_margin: float | None = None
    max_sample_rate: float | None = None
    delay_samples: float = 0.0
    sample_rate_hz: float | None = None

    def __post_init__(self) -> None:
        if self.kind not in OBJECTIVES:
            raise ParameterError(f"--objective {self.kind!r} is unknown; use one of {', '.join(OBJECTIVES)}.")
        if self.kind == "size" and self.min_decay is None:
            raise ParameterError(
                "--objective size needs --min-decay R (the decay rate [1/s] the whole set "
                "must keep), e.g. --min-decay 1000."
            )
        if self.kind == "decay" and self.min_decay is not None:
            raise ParameterError(
                f"--min-decay {self.min_decay!r} is the requirement of --objective size; the "
                f"decay objective maximises the rate itself, so drop --min-decay or use "
                f"--objective size."
            )
        _optional_positive("min_decay", self.min_decay, allow_zero=True)
        _optional_positive("min_condition_margin", self.min_condition_margin)
        _optional_positive("max_peak_torque", self.max_peak_torque)
        _optional_positive("torque_periods", self.torque_periods)
        _optional_positive("max_feedback_gain", self.max_feedback_gain)
        for name in ("min_disk_margin", "min_delay_margin", "max_sample_rate", "sample_rate_hz"):
            _optional_positive(name, getattr(self, name))
        _optional_positive("delay_samples", self.delay_samples, allow_zero=True)
        d = float(self.initial_deflection)
        if not (math.isfinite(d) and d != 0.0):
            raise ParameterError(
                f"initial_deflection = {self.initial_deflection!r} m must be finite and nonzero, e.g. 1e-7."
            )
        z = self.min_damping_ratio
        if z is not None and not (0.0 < float(z) < 1.0):
            raise ParameterError(f"min_damping_ratio = {z!r} must lie in (0, 1).")

    def to_dict(self) -> dict:
        """JSON-friendly dict."""
        return dict(self.__dict__)
