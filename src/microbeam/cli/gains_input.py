"""The gains of the command line and the controller they give (``--a/--eps/--omega/--si``, ``--gains-file``).

Every command that takes gains turns them into a controller here, once
(:func:`design_from_cli`): the paper's one-mode controlled Lagrangian (eqs. 10, 14, 20) on the
one-mode design model, or, for a gains file of the N-mode family
(:mod:`microbeam.control.gains_file`), the N-mode controlled Lagrangian (docs/nmode.md) on the
K-mode design model. The gain flags are one-mode only; a file is never combined with them.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

import typer

from microbeam.cli.common import CliExitError, scenario_model
from microbeam.errors import ParameterError

__all__ = [
    "AOpt",
    "CliDesign",
    "EpsOpt",
    "GainsFileOpt",
    "OmegaOpt",
    "SiOpt",
    "design_from_cli",
    "design_inputs_from_cli",
    "design_label",
    "design_law",
    "gains_from_cli",
    "gains_from_flags",
]

AOpt = Annotated[tuple[float, float, float] | None,
                 typer.Option("--a", help="abar1 abar2 abar3: M-hat^-1 relative to M^-1 (eq. 10).")]
EpsOpt = Annotated[float | None, typer.Option(
    "--epsbar", "--eps", help="epsbar = eps/(m22 omega_1^2) (eq. 20), the name of every gains file; "
                              "--eps is an alias.")]
OmegaOpt = Annotated[float | None, typer.Option("--omega", help="omegabar = omega/(m22 omega_1) (eq. 14).")]
SiOpt = Annotated[bool, typer.Option("--si", help="Read --a/--eps/--omega as SI values.")]
GainsFileOpt = Annotated[Path | None, typer.Option(
    "--gains-file", help="JSON file of normalised gains ({'abar': [...], 'epsbar': e, 'omegabar': w}, "
                         "the output of tune/design --json, or the N-mode file of tune --design-modes K "
                         "--gains-out); not combined with --a/--eps/--omega/--si.")]


def gains_from_flags(a: list[float] | None, eps: float | None, omega: float | None):
    """Normalised gains from the flags, the defaults filling in what is not given."""
    from microbeam.control.gains import DEFAULT_GAINS, Gains

    g = DEFAULT_GAINS
    return Gains(
        abar=tuple(a) if a is not None else g.abar,
        epsbar=g.epsbar if eps is None else eps,
        omegabar=g.omegabar if omega is None else omega,
    )


def _file_gains(a, eps, omega, si: bool, gains_file: Path):
    """The gains of ``--gains-file`` (either family), refused beside a gain flag."""
    from microbeam.control.gains_file import read_gains_file

    given = [f for f, v in (("--a", a), ("--eps", eps), ("--omega", omega), ("--si", si or None))
             if v is not None]
    if given:
        raise CliExitError(2, f"error: --gains-file {str(gains_file)!r} and {'/'.join(given)} both give "
                              f"gains; use one (the file holds all the normalised gains, and the flags "
                              f"are the one-mode gains only).")
    return read_gains_file(gains_file)


def gains_from_cli(model, a, eps, omega, si: bool, gains_file: Path | None = None):
    """Gains from the CLI flags (normalised, or SI with ``--si``), or from ``--gains-file``.

    The file holds all the normalised gains, so it is not combined with the gain flags: both
    given is an error (docs/cli.md), not a silent precedence. A file of the N-mode family gives
    :class:`~microbeam.control.gains_file.NModeFileGains`; the rest give
    :class:`~microbeam.control.gains.Gains` (``model``: the one-mode design model, for ``--si``).
    """
    from microbeam.control.gains import DEFAULT_GAINS, Gains, GainsSI

    if gains_file is not None:
        return _file_gains(a, eps, omega, si, gains_file)
    if not si:
        return gains_from_flags(list(a) if a else None, eps, omega)
    d = DEFAULT_GAINS.to_si(model)
    a = a or (d.a1, d.a2, d.a3)
    return Gains.from_si(model, GainsSI(a1=a[0], a2=a[1], a3=a[2],
                                        eps=d.eps if eps is None else eps,
                                        omega=d.omega if omega is None else omega))


@dataclass(frozen=True)
class CliDesign:
    """The controller the gain options give, with its design model and gains.

    Attributes
    ----------
    model : HubBeamModel
        The design model: one mode (paper family) or K modes (N-mode family); eq. (2) kinetics.
    gains : Gains or NModeGains
        The normalised gains.
    controller : ControlledLagrangian or NModeControlledLagrangian
        The controller designed on ``model``.
    family : str
        ``"paper"`` or ``"nmode"``.
    """

    model: Any
    gains: Any
    controller: Any
    family: str

    @property
    def label(self) -> str:
        """Which design model, for the commands' text output."""
        return design_label(self.model, self.family)

    def require_paper(self, what: str) -> None:
        """Refuse the N-mode family where a command handles the one-mode CL only.

        Parameters
        ----------
        what : str
            The command or option, for the message.
        """
        if self.family != "paper":
            raise ParameterError(f"{what} takes the one-mode CL gains (abar, epsbar, omegabar) only, but the "
                                 f"gains file holds the {self.model.n_modes}-mode N-mode family; use a "
                                 f"one-mode gains file or the gain flags.")


def design_label(model, family: str) -> str:
    """Which design model (``"the one-mode model"`` or the K-mode one), for the commands' text."""
    if family == "paper":
        return "the one-mode model"
    return f"the {model.n_modes}-mode model (N-mode CL, docs/nmode.md)"


def design_from_cli(config: Path | None, a, eps, omega, si: bool, gains_file: Path | None, *,
                    n_plant: int | None = None, nonlinearity: str | None = None, theory: str | None = None,
                    length_scale: float | None = None, check: bool = True,
                    modes_flag: str = "--modes") -> CliDesign:
    """The controller of the gain options, on its design model (the one place commands build it).

    Parameters
    ----------
    config : Path or None
        The scenario (``--config``).
    a, eps, omega, si
        The one-mode gain flags (``--a/--eps/--omega/--si``).
    gains_file : Path or None
        ``--gains-file`` (either family, :mod:`microbeam.control.gains_file`).
    n_plant : int, optional
        Modes N of the plant the controller will drive: an N-mode design of K > N modes is
        refused (the law reads K plant modes).
    nonlinearity, theory, length_scale : optional
        Of the design model (``--design-nonlinearity``, ``--theory``, ``--length-scale``).
    check : bool
        Refuse gains that violate eq. (26) (one mode) or its N-mode form (docs/nmode.md): the
        :class:`~microbeam.errors.GainConditionError` exits with status 3.
    modes_flag : str
        The option that gave ``n_plant``, for the message.

    Returns
    -------
    CliDesign
        Design model, gains, controller and family.
    """
    model, gains, family = design_inputs_from_cli(config, a, eps, omega, si, gains_file, n_plant=n_plant,
                                                  nonlinearity=nonlinearity, theory=theory,
                                                  length_scale=length_scale, modes_flag=modes_flag)
    return CliDesign(model, gains, design_law(model, gains, check=check), family)


def design_law(model, gains, *, check: bool = True):
    """The controlled Lagrangian of ``gains`` on ``model``: eq. (10)'s for :class:`Gains`, the N-mode
    law (docs/nmode.md) for :class:`NModeGains` (``check``: refuse gains violating eq. 26)."""
    from microbeam.control.lagrangian import design_controlled_lagrangian
    from microbeam.control.nmode.gainset import NModeGains
    from microbeam.control.nmode.law import design_nmode_controlled_lagrangian

    if isinstance(gains, NModeGains):
        return design_nmode_controlled_lagrangian(model, gains, check=check)
    return design_controlled_lagrangian(model, gains, check=check)


def design_inputs_from_cli(config: Path | None, a, eps, omega, si: bool, gains_file: Path | None, *,
                           n_plant: int | None = None, nonlinearity: str | None = None,
                           theory: str | None = None, length_scale: float | None = None,
                           modes_flag: str = "--modes"):
    """The design model and the gains of the gain options, before any design (:func:`design_from_cli`).

    Returns
    -------
    tuple
        ``(model, gains, family)``: the one-mode design model and :class:`Gains` (``"paper"``),
        or the K-mode design model and :class:`NModeGains` (``"nmode"``).
    """
    from microbeam.control.gains_file import NModeFileGains

    g = _file_gains(a, eps, omega, si, gains_file) if gains_file is not None else None
    if isinstance(g, NModeFileGains):
        k = g.design_modes
        if n_plant is not None and n_plant < k:
            raise ParameterError(f"--gains-file {str(gains_file)!r} holds an N-mode design on K = {k} modes, "
                                 f"but the plant has {modes_flag} {n_plant}; the law needs a plant of at "
                                 f"least {k} modes ({modes_flag} {k} or more).")
        model = scenario_model(config, k, theory, length_scale, nonlinearity=nonlinearity, design=True)
        return model, g.gains, "nmode"
    model = scenario_model(config, 1, theory, length_scale, nonlinearity=nonlinearity, design=True)
    return model, (g if g is not None else gains_from_cli(model, a, eps, omega, si)), "paper"
