"""How the continuous law is implemented: sample rate, computation delay, sensors, observer, limits.

:class:`Implementation` is validated at construction and carried by every result of
:mod:`microbeam.implement`, so each number says at which rate, delay, sensors, noise and seed it
was made. The computation delay is ``tau_d = D T`` with ``T = 1/f_s`` and ``D = d + theta``
samples (``d`` whole samples, ``0 <= theta < 1`` a fraction): the command computed from the
sample ``x(kT)`` acts on ``[kT + tau_d, (k+1)T + tau_d)``. It is given either in samples (kept
when the rate changes, as for a pipeline of ``d`` stages) or in seconds (a fixed latency).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from microbeam.errors import ParameterError
from microbeam.implement.noisespec import NoiseSpec
from microbeam.implement.sensors import check_sensors
from microbeam.record import Record, quantity

__all__ = ["MAX_DELAY_SAMPLES", "OBSERVERS", "Implementation", "check_count"]

#: Observer kinds: ``none`` (the law reads the exact state), ``luenberger`` (pole placement),
#: ``kalman`` (steady-state Kalman predictor, python-control ``dlqe``).
OBSERVERS = ("none", "luenberger", "kalman")

#: A delay within this many samples of a whole number is that whole number (``0.5e-6 * 2e6``).
SNAP = 1e-9
#: Most samples of delay: each adds a register (a state) to the sampled loop.
MAX_DELAY_SAMPLES = 1000


def _positive(name: str, value: object, *, zero: bool = False, fix: str = "") -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise ParameterError(f"{name} = {value!r} is not a number; {fix}")
    v = float(value)
    if not math.isfinite(v) or v < 0 or (v == 0 and not zero):
        raise ParameterError(f"{name} = {value!r} must be finite and {'>= 0' if zero else '> 0'}; {fix}")
    return v


def check_count(name: str, value: object, minimum: int) -> int:
    """``value`` as an int if it is a whole number ``>= minimum``, else a one-line error.

    Parameters
    ----------
    name : str
        Name of the argument (for the message).
    value : object
        The value.
    minimum : int
        Smallest allowed value.

    Returns
    -------
    int
        ``value``.
    """
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise ParameterError(f"{name} = {value!r} must be an integer >= {minimum}.")
    return int(value)


@dataclass(frozen=True, repr=False)
class Implementation(Record):
    """A digital implementation of a controller (validated at construction).

    Parameters
    ----------
    rate_hz : float
        Sample rate f_s [Hz].
    delay_samples : float, optional
        Computation delay D in samples (whole and fractional part); kept when the rate changes.
    delay_seconds : float, optional
        Computation delay tau_d [s]; kept when the rate changes. Give at most one of the two
        (neither: no delay).
    sensors : tuple of str
        Outputs read by an observer (:data:`~microbeam.implement.sensors.SENSORS`).
    observer : str
        One of :data:`OBSERVERS`.
    noise : NoiseSpec, optional
        Noise and quantisation; None: noiseless and unquantised.
    tau_max : float, optional
        Torque saturation ``|tau| <= tau_max`` [N m]; None: unlimited.
    seed : int
        Seed of every random draw (noise of the hybrid simulation, Monte Carlo).
    observer_speed : float
        Luenberger observer: its poles are ``exp(speed lambda T)`` for the continuous
        closed-loop eigenvalues lambda of the design model (> 0; 2 = twice as fast).
    """

    rate_hz: float = quantity("Hz", "sample rate f_s", key="sample_rate_hz")
    delay_samples: float | None = quantity("samples", "computation delay D", default=None)
    delay_seconds: float | None = quantity("s", "computation delay tau_d", key="delay_s", default=None)
    sensors: tuple[str, ...] = quantity("", "outputs read by the observer", default=("hub", "tip"))
    observer: str = quantity("", "none, luenberger or kalman", default="none")
    noise: NoiseSpec | None = quantity("", "noise densities and quantisation", default=None)
    tau_max: float | None = quantity("N m", "torque saturation |tau| <= tau_max", key="tau_max_N_m",
                                     default=None)
    seed: int = quantity("", "seed of every random draw", default=0)
    observer_speed: float = quantity("1", "Luenberger poles exp(speed lambda T)", default=2.0)

    def __post_init__(self) -> None:
        _positive("rate_hz", self.rate_hz, fix="give the sample rate in Hz, e.g. 2e6.")
        object.__setattr__(self, "rate_hz", float(self.rate_hz))
        if self.delay_samples is not None and self.delay_seconds is not None:
            raise ParameterError(
                f"delay_samples = {self.delay_samples!r} and delay_seconds = {self.delay_seconds!r} are "
                "both given; give the computation delay once, in samples or in seconds."
            )
        for name in ("delay_samples", "delay_seconds"):
            if getattr(self, name) is not None:
                object.__setattr__(
                    self,
                    name,
                    _positive(name, getattr(self, name), zero=True, fix="a computation delay is >= 0."),
                )
        if self.delay > MAX_DELAY_SAMPLES:
            raise ParameterError(
                f"the delay is {self.delay:.6g} samples at {self.rate_hz:.6g} Hz, more than "
                f"{MAX_DELAY_SAMPLES}: each sample of delay adds a state to the sampled loop; lower the rate "
                "or the delay."
            )
        object.__setattr__(self, "sensors", check_sensors(self.sensors))
        if self.observer not in OBSERVERS:
            raise ParameterError(f"Unknown observer {self.observer!r}; use one of {', '.join(OBSERVERS)}.")
        if self.observer != "none" and "hub" not in self.sensors:
            raise ParameterError(
                f"An observer needs the hub-angle sensor but sensors = {','.join(self.sensors) or '()'}: "
                "q_theta and qdot_theta do not enter the beam equation, so the rigid-body mode is "
                "unobservable from beam sensors; add 'hub' (e.g. sensors 'hub,tip')."
            )
        if self.noise is not None and not isinstance(self.noise, NoiseSpec):
            raise ParameterError(
                f"noise must be a NoiseSpec or None, got {type(self.noise).__name__}; "
                "e.g. NoiseSpec.parse('default')."
            )
        if self.observer == "none" and self.noise is not None and self.noise.reads_sensors:
            raise ParameterError(
                "The noise spec has sensor noise or an ADC resolution but observer = 'none' reads the exact "
                "state, not the sensors; choose observer 'kalman' or 'luenberger', or give only actuator "
                "noise (e.g. 'torque=1e-16,dac=16')."
            )
        if self.tau_max is not None:
            object.__setattr__(
                self,
                "tau_max",
                _positive("tau_max", self.tau_max, fix="give the saturation torque in N m, e.g. 1e-10."),
            )
        check_count("seed", self.seed, 0)
        object.__setattr__(
            self,
            "observer_speed",
            _positive("observer_speed", self.observer_speed, fix="e.g. 2 (observer twice as fast)."),
        )

    # ------------------------------------------------------------------------------------------
    @property
    def period_s(self) -> float:
        """Sample period T = 1/f_s [s]."""
        return 1.0 / self.rate_hz

    @property
    def delay(self) -> float:
        """Computation delay D in samples at this rate (``d + theta``)."""
        if self.delay_seconds is not None:
            return self.delay_seconds * self.rate_hz
        return self.delay_samples or 0.0

    @property
    def whole_and_fraction(self) -> tuple[int, float]:
        """``(d, theta)``: whole samples and the fraction ``0 <= theta < 1`` (snapped to 0 within 1e-9)."""
        d_total = self.delay
        d = math.floor(d_total + SNAP)
        theta = d_total - d
        return d, (0.0 if abs(theta) < SNAP else theta)

    @property
    def delay_s(self) -> float:
        """Computation delay tau_d [s]."""
        return self.delay / self.rate_hz

    @property
    def noiseless(self) -> bool:
        """Whether no noise or quantisation enters."""
        return self.noise is None or self.noise.silent

    @property
    def reads(self) -> tuple[str, ...]:
        """The sensors the controller actually reads (none without an observer)."""
        return () if self.observer == "none" else self.sensors

    def with_rate(self, rate_hz: float) -> Implementation:
        """The same implementation at another rate (the delay kept in its own unit).

        Parameters
        ----------
        rate_hz : float
            Sample rate [Hz].

        Returns
        -------
        Implementation
            The copy.
        """
        return replace(self, rate_hz=rate_hz)

    def to_dict(self) -> dict:
        """JSON-friendly dict: rate, delay (samples and seconds), sensors, observer, noise, limits, seed."""
        d, theta = self.whole_and_fraction
        return {
            "sample_rate_hz": self.rate_hz,
            "delay_samples": self.delay,
            "delay_s": self.delay_s,
            "delay_whole_samples": d,
            "delay_fraction": theta,
            "delay_fixed_in": "seconds" if self.delay_seconds is not None else "samples",
            "sensors": list(self.reads),
            "observer": self.observer,
            "noise": None if self.noise is None else self.noise.to_dict(),
            "tau_max_N_m": self.tau_max,
            "seed": self.seed,
            "observer_speed": self.observer_speed if self.observer == "luenberger" else None,
        }
