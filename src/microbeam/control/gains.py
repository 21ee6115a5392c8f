"""Controller gains of the controlled Lagrangian (eqs. 10, 14, 20) in normalised and SI form.

The paper's raw gains span twenty orders of magnitude in SI. The user-facing
form is normalised on the design model (docs/gains.md):

* ``a1 = abar1 (M^-1)_11``, ``a2 = abar2 (M^-1)_12``, ``a3 = abar3 (M^-1)_22``, so
  ``abar = (1, 1, 1)`` gives ``M-hat = M`` (the law is then a hub PD);
* ``eps = epsbar m22 omega_1^2`` [N m / rad^2] and ``omega = omegabar m22 omega_1``
  [N m s / rad], with omega_1 the first locked-hub frequency of the design model.

Every gain may be an array (a batch of gains, broadcast with a batch of design models):
:meth:`Gains.to_si` is then evaluated for the whole batch at once.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from microbeam.batch import Batched, scalar_or_array
from microbeam.display import HtmlRepr
from microbeam.errors import ParameterError
from microbeam.model.assembly import HubBeamModel

__all__ = ["DEFAULT_GAINS", "GAIN_NAMES", "Gains", "GainsSI", "check_damping_gain", "check_gain",
           "require_one_mode"]


@dataclass(frozen=True)
class GainsSI(Batched):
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

    a1: Any
    a2: Any
    a3: Any
    eps: Any
    omega: Any

    def to_dict(self) -> dict[str, float]:
        """Plain dict of the SI gains."""
        return {"a1": self.a1, "a2": self.a2, "a3": self.a3, "eps": self.eps, "omega": self.omega}


@dataclass(frozen=True)
class Gains(Batched, HtmlRepr):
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
        abar = self.abar
        if isinstance(abar, str | bytes) or not hasattr(abar, "__len__"):
            raise ParameterError(f"abar = {abar!r} must be three numbers (abar1, abar2, abar3).")
        if len(abar) != 3:
            raise ParameterError(
                f"abar = {self.abar!r} has {len(abar)} entries; give three (abar1, abar2, abar3)."
            )
        object.__setattr__(self, "abar", tuple(_gain("abar", a, self.abar) for a in abar))
        object.__setattr__(self, "epsbar", _gain("epsbar", self.epsbar, self.epsbar))
        object.__setattr__(self, "omegabar", check_damping_gain(self.omegabar))

    def to_si(self, model: HubBeamModel) -> GainsSI:
        """Convert to SI on a design model (the normalisation of the module docstring).

        Parameters
        ----------
        model : HubBeamModel
            The design model (N = 1), or a batch of them.

        Returns
        -------
        GainsSI
            The SI gains (arrays for a batch).
        """
        minv = np.linalg.inv(model.mass_matrix)
        m22, w1 = model.mass_matrix[..., -1, -1], model.omega1
        return GainsSI(
            a1=scalar_or_array(self.abar[0] * minv[..., 0, 0]),
            a2=scalar_or_array(self.abar[1] * minv[..., 0, -1]),
            a3=scalar_or_array(self.abar[2] * minv[..., -1, -1]),
            eps=scalar_or_array(self.epsbar * m22 * w1**2),
            omega=scalar_or_array(self.omegabar * m22 * w1),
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
        m22, w1 = model.mass_matrix[..., -1, -1], model.omega1
        return cls(
            abar=(si.a1 / minv[..., 0, 0], si.a2 / minv[..., 0, -1], si.a3 / minv[..., -1, -1]),
            epsbar=si.eps / (m22 * w1**2),
            omegabar=si.omega / (m22 * w1),
        )

    def replace(self, **changes: Any) -> Gains:
        """Copy with some fields changed (validated again).

        Parameters
        ----------
        **changes
            ``abar``, ``epsbar`` and/or ``omegabar``.

        Returns
        -------
        Gains
            The new gains.
        """
        return replace(self, **changes)

    def with_gain(self, name: str, value: ArrayLike) -> Gains:
        """Copy with one named gain changed: ``abar1``, ``abar2``, ``abar3``, ``epsbar`` or ``omegabar``.

        Parameters
        ----------
        name : str
            The gain's name (:data:`GAIN_NAMES`).
        value : float or array_like
            Its new value.

        Returns
        -------
        Gains
            The new gains.
        """
        if name not in GAIN_NAMES:
            raise ParameterError(f"Unknown gain {name!r}; valid gains are {', '.join(GAIN_NAMES)}.")
        if name.startswith("abar"):
            abar = list(self.abar)
            abar[int(name[-1]) - 1] = value
            return self.replace(abar=tuple(abar))
        return self.replace(**{name: value})

    def to_dict(self) -> dict:
        """Plain dict of the normalised gains (lists for a batch)."""
        def plain(x: Any) -> Any:
            return x.tolist() if isinstance(x, np.ndarray) else x

        return {"abar": [plain(a) for a in self.abar], "epsbar": plain(self.epsbar),
                "omegabar": plain(self.omegabar)}

    def __str__(self) -> str:
        def fmt(x: Any) -> str:
            return f"{x:g}" if isinstance(x, float) else np.array2string(np.asarray(x), precision=6)

        a = ", ".join(fmt(x) for x in self.abar)
        return f"abar=({a}), epsbar={fmt(self.epsbar)}, omegabar={fmt(self.omegabar)}"


def require_one_mode(model: HubBeamModel, what: str) -> None:
    """Raise :class:`ParameterError` unless ``model`` is the one-mode model of eqs. (2)–(4).

    Parameters
    ----------
    model : HubBeamModel
        The design model to check.
    what : str
        The function asking, for the message.
    """
    if not isinstance(model, HubBeamModel):
        raise ParameterError(
            f"{what} needs a HubBeamModel, got {type(model).__name__}; build one with "
            f"HubBeamModel.from_device(device, n_modes=1)."
        )
    if model.n_modes != 1:
        raise ParameterError(
            f"{what} is derived for the one-mode model of eq. (4), but the design model has "
            f"n_modes = {model.n_modes}; design on HubBeamModel.from_device(..., n_modes=1) and "
            f"simulate it on a plant with more modes to study spillover."
        )
    if model.kinetics != "paper":
        raise ParameterError(
            f"{what} is derived for the paper's kinetic energy (eq. 2: a constant mass matrix), but the "
            f"design model has kinetics = {model.kinetics!r}; design on HubBeamModel.from_device(..., "
            f"kinetics='paper') and judge the controller on the {model.kinetics!r} plant."
        )


#: Names of the normalised gains, in the order of a gain vector (maps, sweeps, tuning).
GAIN_NAMES: tuple[str, ...] = ("abar1", "abar2", "abar3", "epsbar", "omegabar")


def check_gain(name: str, value: Any) -> float | np.ndarray:
    """One normalised gain as a float, or a read-only float64 array (a batch), checked finite.

    The validator of :class:`Gains` (eqs. 10, 14, 20), shared by the N-mode gains of
    :mod:`microbeam.control.nmode.law`.

    Parameters
    ----------
    name : str
        The gain's name, for the message.
    value : float or array_like
        Its value(s).

    Returns
    -------
    float or numpy.ndarray
        The checked value.

    Raises
    ------
    ParameterError
        If it is a boolean, not numeric or not finite.
    """
    return _gain(name, value, value)


def check_damping_gain(omegabar: Any) -> float | np.ndarray:
    """The damping-injection gain omegabar (eq. 14), checked finite and >= 0.

    Parameters
    ----------
    omegabar : float or array_like
        omega / (m_theta omega_1) [-]; 0 switches the damping injection off.

    Returns
    -------
    float or numpy.ndarray
        The checked value.

    Raises
    ------
    ParameterError
        If it is not finite or negative.
    """
    out = _gain("omegabar", omegabar, omegabar)
    if np.any(np.asarray(out) < 0):
        raise ParameterError(
            f"omegabar = {float(np.min(out))!r} must be >= 0: eq. (14) needs omega > 0 for damping "
            f"injection (0 switches it off)."
        )
    return out


def _gain(name: str, value: Any, shown: Any) -> float | np.ndarray:
    """One gain as a float, or as a read-only float64 array (a batch), checked finite."""
    if isinstance(value, bool | np.bool_):
        raise ParameterError(f"Gain {name} = {shown!r} is a boolean; give finite numbers.")
    if isinstance(value, numbers.Real) or (isinstance(value, np.ndarray) and value.ndim == 0):
        out = float(value)
    else:
        try:
            out = np.array(value, dtype=np.float64)
        except (TypeError, ValueError):
            raise ParameterError(f"{name} = {shown!r} must be numbers (abar1, abar2, abar3).") from None
        out.setflags(write=False)
    if not np.all(np.isfinite(out)):
        raise ParameterError(f"Gain {name} = {shown!r} is not finite; give finite gains.")
    return out


#: Default gains of the paper's reproduction (Figures 2-4) -- the one place they are kept.
#: abar2 was found by :func:`microbeam.robustness.calibrate_default_gains` (Brent's method on
#: abar2 with abar1 = abar3 = 1) so that the critical beam-length error of the fixed-gain
#: closed loop is -0.075, in the middle of the paper's (-0.08, -0.07); the value is rounded to
#: 5 digits (critical error -0.075001). epsbar and omegabar do not move the critical error;
#: omegabar = 0.2 gives a slowest nominal decay rate of 2364 1/s, within 13 % of the best one
#: (2694 1/s at omegabar ~ 0.33; docs/gains.md has the table).
#: Figure 2 uses the same gains with omegabar = 0.
DEFAULT_GAINS = Gains(abar=(1.0, 1.9136, 1.0), epsbar=1.0, omegabar=0.2)
