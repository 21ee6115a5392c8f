"""Controller gains of the controlled Lagrangian (eqs. 10, 14, 20) in normalised and SI form.

The paper's raw gains span twenty orders of magnitude in SI. The user-facing
form (DESIGN.md) is normalised on the design model:

* ``a1 = abar1 (M^-1)_11``, ``a2 = abar2 (M^-1)_12``, ``a3 = abar3 (M^-1)_22``, so
  ``abar = (1, 1, 1)`` gives ``M-hat = M`` (the law is then a hub PD);
* ``eps = epsbar m22 omega_1^2`` [N m / rad^2] and ``omega = omegabar m22 omega_1``
  [N m s / rad], with omega_1 the first locked-hub frequency of the design model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from microbeam.errors import ParameterError
from microbeam.model import HubBeamModel

__all__ = ["DEFAULT_GAINS", "Gains", "GainsSI"]


@dataclass(frozen=True)
class GainsSI:
    """Gains of eqs. (10), (14) and (20) in SI units.

    Attributes
    ----------
    a1 : float
        (M-hat^-1)_11 [1/kg].
    a2 : float
        (M-hat^-1)_12 [1/(kg m)].
    a3 : float
        (M-hat^-1)_22 [1/(kg m^2)].
    eps : float
        Potential-shaping gain epsilon of eq. (20) [N m / rad^2].
    omega : float
        Damping-injection gain omega of eq. (14) [N m s / rad].
    """

    a1: float
    a2: float
    a3: float
    eps: float
    omega: float

    def to_dict(self) -> dict[str, float]:
        """Plain dict of the SI gains."""
        return {"a1": self.a1, "a2": self.a2, "a3": self.a3, "eps": self.eps, "omega": self.omega}


@dataclass(frozen=True)
class Gains:
    """Normalised controlled-Lagrangian gains (see the module docstring).

    Parameters
    ----------
    abar : tuple of float
        ``(abar1, abar2, abar3)`` [-]: M-hat^-1 relative to the entries of M^-1 (eq. 10).
    epsbar : float
        epsilon / (m22 omega_1^2) [-] (eq. 20).
    omegabar : float
        omega / (m22 omega_1) [-] (eq. 14); 0 means no damping injection.
    """

    abar: tuple[float, float, float] = (1.0, 1.0, 1.0)
    epsbar: float = 1.0
    omegabar: float = 0.0

    def __post_init__(self) -> None:
        try:
            abar = tuple(float(a) for a in self.abar)
        except (TypeError, ValueError):
            raise ParameterError(
                f"abar = {self.abar!r} must be three numbers (abar1, abar2, abar3)."
            ) from None
        if len(abar) != 3:
            raise ParameterError(
                f"abar = {self.abar!r} has {len(abar)} entries; give three (abar1, abar2, abar3)."
            )
        object.__setattr__(self, "abar", abar)
        for name in ("epsbar", "omegabar"):
            object.__setattr__(self, name, float(getattr(self, name)))
        for name, value in (("abar", abar), ("epsbar", self.epsbar), ("omegabar", self.omegabar)):
            if not np.all(np.isfinite(value)):
                raise ParameterError(f"Gain {name} = {value!r} is not finite; give finite gains.")
        if self.omegabar < 0:
            raise ParameterError(
                f"omegabar = {self.omegabar!r} must be >= 0: eq. (14) needs omega > 0 for damping "
                f"injection (0 switches it off)."
            )

    def to_si(self, model: HubBeamModel) -> GainsSI:
        """Convert to SI on a design model (DESIGN.md normalisation).

        Parameters
        ----------
        model : HubBeamModel
            The design model (N = 1).

        Returns
        -------
        GainsSI
            The SI gains.
        """
        minv = np.linalg.inv(model.mass_matrix)
        m22, w1 = model.mass_matrix[-1, -1], model.omega1
        return GainsSI(
            a1=self.abar[0] * minv[0, 0],
            a2=self.abar[1] * minv[0, -1],
            a3=self.abar[2] * minv[-1, -1],
            eps=self.epsbar * m22 * w1**2,
            omega=self.omegabar * m22 * w1,
        )

    @classmethod
    def from_si(cls, model: HubBeamModel, si: GainsSI) -> Gains:
        """Normalise SI gains on a design model (inverse of :meth:`to_si`).

        Parameters
        ----------
        model : HubBeamModel
            The design model (N = 1).
        si : GainsSI
            Gains in SI.

        Returns
        -------
        Gains
            The normalised gains.
        """
        minv = np.linalg.inv(model.mass_matrix)
        m22, w1 = model.mass_matrix[-1, -1], model.omega1
        return cls(
            abar=(si.a1 / minv[0, 0], si.a2 / minv[0, -1], si.a3 / minv[-1, -1]),
            epsbar=si.eps / (m22 * w1**2),
            omegabar=si.omega / (m22 * w1),
        )

    def replace(self, **changes) -> Gains:
        """Copy with some fields changed."""
        from dataclasses import replace

        return replace(self, **changes)

    def to_dict(self) -> dict:
        """Plain dict of the normalised gains."""
        return {"abar": list(self.abar), "epsbar": self.epsbar, "omegabar": self.omegabar}

    def __str__(self) -> str:
        a = ", ".join(f"{x:g}" for x in self.abar)
        return f"abar=({a}), epsbar={self.epsbar:g}, omegabar={self.omegabar:g}"


#: Default gains of the paper's reproduction (Figures 2-4) -- the one place they are kept.
#: abar2 was found by :func:`microbeam.robustness.calibrate_default_gains` (Brent's method on
#: abar2 with abar1 = abar3 = 1) so that the critical beam-length error of the fixed-gain
#: closed loop is -0.075, in the middle of the paper's (-0.08, -0.07); the value is rounded to
#: 5 digits (critical error -0.075001). epsbar and omegabar do not move the critical error;
#: omegabar = 0.2 gives a slowest nominal decay rate of 2364 1/s, within 13 % of the best one
#: (2694 1/s at omegabar ~ 0.33; docs/gains.md has the table).
#: Figure 2 uses the same gains with omegabar = 0.
DEFAULT_GAINS = Gains(abar=(1.0, 1.9136, 1.0), epsbar=1.0, omegabar=0.2)
