"""The gains the tuning searches: boxes of normalised gains of the paper's or the N-mode family.

A candidate is a vector of normalised gains: the paper's ``(abar1, abar2, abar3, epsbar,
omegabar)`` of eqs. (10), (14), (20), or the N-mode gains of :mod:`microbeam.control.nmode.gainset`
with kappabar fixed. :class:`GainSpace` maps search vectors (log10 on log axes) to batches of
gains, designs their controllers and checks eq. (26) (or its N-mode form) for the whole batch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from microbeam.control.certificate import check_gains
from microbeam.control.gains import GAIN_NAMES, Gains
from microbeam.control.lagrangian import design_controlled_lagrangian
from microbeam.control.nmode.conditions import check_nmode_gains
from microbeam.control.nmode.gainset import NModeGains
from microbeam.control.nmode.law import design_nmode_controlled_lagrangian
from microbeam.docstrings import filldoc
from microbeam.errors import ParameterError
from microbeam.model.assembly import HubBeamModel

__all__ = ["GainSpace", "default_space"]


@dataclass(frozen=True)
class GainSpace:
    """The box of normalised gains the search explores (log10 axes where ``log``).

    Parameters
    ----------
    family : str
        ``"paper"`` (one-mode design of eqs. 5-20) or ``"nmode"`` (docs/nmode.md).
    names : tuple of str
        Searched gains, in the order of a candidate vector.
    lower, upper : tuple of float
        Bounds of each gain (in gain units, > 0 on log axes).
    log : tuple of bool
        Search ``log10(gain)`` instead of the gain.
    fixed : tuple of (str, float)
        Gains held fixed (the N-mode family fixes kappabar = 1: the law is invariant under
        the scaling of the shaped Lagrangian, docs/nmode.md section 6).
    """

    family: str
    names: tuple[str, ...]
    lower: tuple[float, ...]
    upper: tuple[float, ...]
    log: tuple[bool, ...]
    fixed: tuple[tuple[str, float], ...] = ()

    def __post_init__(self) -> None:
        if self.family not in ("paper", "nmode"):
            raise ParameterError(f"Gain family {self.family!r} is unknown; use 'paper' or 'nmode'.")
        allowed = GAIN_NAMES if self.family == "paper" else ("sigmabar", "betabar", "epsbar", "omegabar")
        for name, a, b, lg in zip(self.names, self.lower, self.upper, self.log, strict=True):
            if name not in allowed:
                raise ParameterError(
                    f"Gain {name!r} is not searched in the {self.family!r} family; "
                    f"valid names are {', '.join(allowed)}."
                )
            if not (math.isfinite(a) and math.isfinite(b) and a < b and (a > 0 or not lg)):
                raise ParameterError(
                    f"Bounds of {name} = {a:g}:{b:g} must be finite with LO < HI"
                    f"{' and LO > 0 (a log axis)' if lg else ''}; e.g. {name}=0.1:10."
                )

    def with_bounds(self, bounds: dict[str, tuple[float, float]]) -> GainSpace:
        """The same space with some bounds replaced.

        Parameters
        ----------
        bounds : dict
            Gain name -> ``(lo, hi)``.

        Returns
        -------
        GainSpace
            The new space (validated).
        """
        for name in bounds:
            if name not in self.names:
                raise ParameterError(
                    f"--bounds names {name!r}, which is not searched; searched gains are "
                    f"{', '.join(self.names)}."
                )
        lo = tuple(
            float(bounds[n][0]) if n in bounds else a for n, a in zip(self.names, self.lower, strict=True)
        )
        hi = tuple(
            float(bounds[n][1]) if n in bounds else b for n, b in zip(self.names, self.upper, strict=True)
        )
        return GainSpace(self.family, self.names, lo, hi, self.log, self.fixed)

    def search_bounds(self) -> list[tuple[float, float]]:
        """Bounds of the search coordinates (log10 on log axes)."""
        return [
            (math.log10(a), math.log10(b)) if lg else (a, b)
            for a, b, lg in zip(self.lower, self.upper, self.log, strict=True)
        ]

    def values(self, x: np.ndarray) -> dict[str, np.ndarray]:
        """Gain values of search vectors (fixed gains included).

        Parameters
        ----------
        x : numpy.ndarray
            ``(..., d)`` search coordinates.

        Returns
        -------
        dict
            Gain name -> array of shape ``(...)``.
        """
        x = np.asarray(x, dtype=float)
        out = {
            n: (10.0 ** x[..., i] if lg else x[..., i])
            for i, (n, lg) in enumerate(zip(self.names, self.log, strict=True))
        }
        for name, v in self.fixed:
            out[name] = np.full(x.shape[:-1], float(v))
        return out

    def to_gains(self, x: np.ndarray) -> Gains | NModeGains:
        """The gains of search vectors ``x`` (a batch for ``x`` of shape ``(P, d)``).

        Parameters
        ----------
        x : numpy.ndarray
            ``(d,)`` or ``(P, d)`` search coordinates.

        Returns
        -------
        Gains or NModeGains
            The normalised gains.
        """
        v = self.values(x)
        if self.family == "paper":
            return Gains(
                abar=(v["abar1"], v["abar2"], v["abar3"]), epsbar=v["epsbar"], omegabar=v["omegabar"]
            )
        return NModeGains(**v)

    def at_bounds(self, x: np.ndarray, rel: float = 1e-3) -> list[str]:
        """Names of the gains of one search vector that sit on a bound.

        Parameters
        ----------
        x : numpy.ndarray
            ``(d,)`` search coordinates.
        rel : float
            Distance to a bound, relative to the axis length, that counts as on it.

        Returns
        -------
        list of str
            The gains on a bound (the search box limited the result there).
        """
        out = []
        for i, (a, b) in enumerate(self.search_bounds()):
            if min(x[i] - a, b - x[i]) <= rel * (b - a):
                out.append(self.names[i])
        return out

    @filldoc
    def design(self, model: HubBeamModel, gains: Gains | NModeGains):
        """Controllers of ``gains`` on the design model (no gain check; a batch for batched gains).

        {section_model_gains_family}

        Returns
        -------
        ControlledLagrangian or NModeControlledLagrangian
            The controller(s).
        """
        if self.family == "paper":
            return design_controlled_lagrangian(model, gains, check=False)
        return design_nmode_controlled_lagrangian(model, gains, check=False)

    @filldoc
    def check(self, model: HubBeamModel, gains: Gains | NModeGains):
        """Eqs. (22)-(26) (or their N-mode form) for ``gains``.

        {section_model_gains_family}

        Returns
        -------
        GainCheck
            Conditions, margins and Hessian (arrays over the batch).
        """
        return check_gains(model, gains) if self.family == "paper" else check_nmode_gains(model, gains)

    def to_dict(self) -> dict:
        """JSON-friendly description of the box."""
        return {
            "family": self.family,
            "fixed": dict(self.fixed),
            "bounds": {n: [a, b] for n, a, b in zip(self.names, self.lower, self.upper, strict=True)},
            "log_axes": [n for n, lg in zip(self.names, self.log, strict=True) if lg],
        }


def default_space(family: str) -> GainSpace:
    """The default search box of a gain family (docs/tuning.md).

    Parameters
    ----------
    family : str
        ``"paper"`` or ``"nmode"``.

    Returns
    -------
    GainSpace
        Paper: abar1, abar3 in [0.1, 10] (log), abar2 in [-10, 10], epsbar, omegabar in
        [0.01, 100] (log). N-mode: kappabar = 1, sigmabar in [-20, 20], betabar in [0.01, 100],
        epsbar in [0.001, 100], omegabar in [0.01, 1000] (log).
    """
    if family == "paper":
        return GainSpace(
            "paper",
            GAIN_NAMES,
            (0.1, -10.0, 0.1, 0.01, 0.01),
            (10.0, 10.0, 10.0, 100.0, 100.0),
            (True, False, True, True, True),
        )
    if family == "nmode":
        return GainSpace(
            "nmode",
            ("sigmabar", "betabar", "epsbar", "omegabar"),
            (-20.0, 0.01, 1e-3, 0.01),
            (20.0, 100.0, 100.0, 1000.0),
            (False, True, True, True),
            (("kappabar", 1.0),),
        )
    raise ParameterError(f"Gain family {family!r} is unknown; use 'paper' or 'nmode'.")
