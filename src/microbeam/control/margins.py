"""Stability margins at the plant input: gain, phase, disk (balanced) and delay margins.

The loop is broken at the hub torque, where the actuator acts. A plant under any controller
of :mod:`microbeam.control` (the paper's law of eq. 15, a tuned one, the N-mode law, LQR, PD)
is linearised by :func:`~microbeam.implement.continuous.linear_loop` into ``x' = A x + B u``,
``u = K x``; the return ratio at the plant input is

    L(s) = -K (sI - A)^-1 B                       continuous,
    L(z) = -K Sx (zI - Aa)^-1 Ba,  z = e^{j w T}    sampled with its delay (ZOH),

the sampled form from :mod:`microbeam.implement.sampling`.

From ``L`` on the imaginary axis (or the unit circle):

* **gain margin**: the factors ``g = -1 / L(jw)`` at the phase crossovers (``L`` real and
  negative); ``gain_margin_upper`` the smallest above 1, ``gain_margin_lower`` the largest below
  1 (a free hub under PD-like feedback loses stability when its gain is *reduced*, so the lower
  margin is the one that binds). ``gain_margin`` is the one nearer 1 in dB (python-control's
  convention);
* **phase margin**: ``arg L(jw_c) + 180 deg`` at the gain crossovers ``|L(jw_c)| = 1``, the one
  smallest in magnitude;
* **disk margin** (balanced, skew 0; Blight, Dailey and Gangsaas, "Practical control law design
  for aircraft using multivariable techniques", Int. J. Control 59, 1994; Seiler, Packard and
  Gahinet, "An introduction to disk margins", IEEE Control Syst. Mag. 40, 2020):
  ``alpha = 1 / max_w |S - 1/2|`` with ``S = 1 / (1 + L)``. The loop stays stable for every
  simultaneous gain and phase change ``f = (1 + alpha d/2) / (1 - alpha d/2)``, ``|d| <= 1``:
  gains within ``+-20 log10((2 + alpha) / (2 - alpha))`` dB and phases within
  ``+-2 atan(alpha / 2)``;
* **delay margin**: continuous, the smallest ``(arg L(jw_c) + pi) mod 2 pi / w_c`` over the
  crossovers (exact for a pure delay at the plant input). Sampled, the extra computation delay
  the sampled loop tolerates is found exactly: the spectral radius of the loop sampled with the
  delay ``tau_d + tau`` (:func:`~microbeam.implement.sampling.sample`) crosses 1 at the margin.

Frequencies come from a log grid refined by Brent's method, with extra points at the open-
and closed-loop modal frequencies, where a lightly damped beam mode puts a narrow peak of
``|S|`` that a plain grid can miss. The margins hold for the linearised loop about the set
point; they are stated with the model they were computed on (:attr:`StabilityMargins.model`).
The frequency-domain arithmetic is :mod:`microbeam.control.frequency`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq

from microbeam.closed_loop import Controller
from microbeam.control.frequency import LoopMargins, loop_margins
from microbeam.errors import ParameterError
from microbeam.model.assembly import HubBeamModel
from microbeam.model.plant import Plant, as_plant

__all__ = ["StabilityMargins", "stability_margins"]

EXTRA_DELAY_SAMPLES = 400.0  # beyond this extra delay, the sampled delay margin is reported as inf


@dataclass(frozen=True)
class StabilityMargins:
    """Margins of a controller on a plant, with the model they hold for (:func:`stability_margins`).

    Attributes
    ----------
    margins : LoopMargins
        Gain, phase, disk and delay margins at the plant input.
    model : dict
        What they were computed on: ``n_modes``, ``kinetics``, ``nonlinearity`` (linearised),
        ``sample_rate_hz`` (None: continuous), ``delay_s`` (the implementation's delay, which the
        delay margin is in addition to).
    """

    margins: LoopMargins
    model: dict = field(default_factory=dict)

    def __getattr__(self, name: str):
        """The fields of :attr:`margins` read through (``m.disk_margin``)."""
        if name in LoopMargins.__dataclass_fields__ or name in ("disk_gain_db", "disk_phase_deg"):
            return getattr(self.margins, name)
        raise AttributeError(f"'StabilityMargins' object has no attribute {name!r}")

    def to_dict(self) -> dict:
        """JSON-friendly dict: the margins and ``computed_on``."""
        return {**self.margins.to_dict(), "computed_on": dict(self.model)}


def _sampled_delay_margin(loop, impl, base_rho: float) -> float:
    """Smallest extra delay [s] that makes the sampled loop's spectral radius reach 1 (exact)."""
    from microbeam.implement.sampling import sample, spectral_radius, state_feedback

    t_s = impl.period_s
    d0 = impl.delay

    def rho(extra: float) -> float:
        total = d0 + extra
        d = math.floor(total + 1e-9)
        theta = total - d if total - d > 1e-9 else 0.0
        sp = sample(loop.a, loop.b, t_s / loop.time_unit, d, theta)
        return float(spectral_radius(state_feedback(sp, loop.k))) - 1.0

    if base_rho >= 1.0:
        return math.nan
    step, prev = 0.05, 0.0
    x = step
    while x <= EXTRA_DELAY_SAMPLES:
        if rho(x) >= 0.0:
            return brentq(rho, prev, x, xtol=1e-10) * t_s
        prev, x = x, x + step * (1 + int(x))
    return math.inf


def stability_margins(plant: Plant | HubBeamModel, controller: Controller, impl=None) -> StabilityMargins:
    """Gain, phase, disk and delay margins at the plant input (module docstring).

    Parameters
    ----------
    plant : Plant or HubBeamModel
        One plant (any number of modes, kinetics and nonlinearity; linearised at the set point).
    controller : Controller
        Any controller of :mod:`microbeam.control` (CL, tuned, N-mode, LQR, PD).
    impl : Implementation, optional
        A digital implementation (rate and computation delay, state feedback); None: continuous.

    Returns
    -------
    StabilityMargins
        The margins and the model they were computed on.
    """
    from microbeam.implement.continuous import linear_loop
    from microbeam.implement.sampling import sample, spectral_radius, state_feedback

    p = as_plant(plant)
    loop = linear_loop(p, controller)
    model = {"n_modes": p.n_modes, "kinetics": p.model.kinetics, "nonlinearity": p.model.nonlinearity,
             "linearised": True, "sample_rate_hz": None, "delay_s": 0.0}
    if impl is None:
        return StabilityMargins(loop_margins(loop.a, loop.b, loop.k, time_unit_s=loop.time_unit), model)
    if getattr(impl, "observer", None) != "none":
        raise ParameterError(
            f"stability_margins takes a state-feedback implementation (observer 'none'), got observer "
            f"{getattr(impl, 'observer', impl)!r}; margins with an observer are not computed here."
        )
    d, theta = impl.whole_and_fraction
    sp = sample(loop.a, loop.b, impl.period_s / loop.time_unit, d, theta)
    kaug = np.concatenate([loop.k, np.zeros(sp.n_registers)])
    lm = loop_margins(sp.aa, sp.ba, kaug, sampled=True, time_unit_s=impl.period_s)
    rho = float(spectral_radius(state_feedback(sp, loop.k)))
    exact = _sampled_delay_margin(loop, impl, rho)
    model.update(sample_rate_hz=impl.rate_hz, delay_s=impl.delay_s)
    return StabilityMargins(
        LoopMargins(**{**lm.__dict__, "delay_margin_s": exact if lm.stable else math.nan}), model
    )
