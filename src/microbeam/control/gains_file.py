"""Gains files (``--gains-file``): the paper's one-mode gains or the N-mode family (docs/cli.md).

Two families of JSON object:

* **paper** (no ``"family"`` key, or ``"family": "paper"``): ``{"abar": [a1, a2, a3],
  "epsbar": e, "omegabar": w}`` (eqs. 10, 14, 20), or an object with such a ``"gains"`` entry
  (what ``microbeam tune --json`` and ``microbeam design --json`` print);
* **nmode**: ``{"family": "nmode", "design_modes": K, "kappabar": k, "sigmabar": s,
  "betabar": b, "epsbar": e, "omegabar": w}``, the normalised gains of the N-mode controlled
  Lagrangian (docs/nmode.md, :class:`~microbeam.control.nmode.gainset.NModeGains`) designed on
  the K-mode design model; ``microbeam tune --design-modes K --gains-out`` writes it
  (:func:`nmode_gains_record`).

:func:`read_gains_file` reads either; :func:`load_gains_file` reads the paper family only (a
sweep's ``[gains] file``) and refuses an N-mode file in one line.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from microbeam.control.gains import Gains
from microbeam.control.nmode.gainset import NMODE_GAIN_NAMES, NModeGains
from microbeam.errors import ConfigError, ParameterError, decode_text, short_repr
from microbeam.model.modes import MAX_MODES

__all__ = [
    "NModeFileGains",
    "gains_family",
    "load_gains_file",
    "nmode_gains_record",
    "paper_gains_from_json",
    "read_gains_file",
    "read_gains_json",
]


@dataclass(frozen=True)
class NModeFileGains:
    """The N-mode gains of a gains file and the design model they belong to.

    Attributes
    ----------
    gains : NModeGains
        The normalised N-mode gains (docs/nmode.md).
    design_modes : int
        Modes K of the design model the law is designed on (>= 2).
    """

    gains: NModeGains
    design_modes: int


def nmode_gains_record(gains: NModeGains, design_modes: int) -> dict[str, Any]:
    """The JSON object of an N-mode gains file (what :func:`read_gains_file` reads back).

    Parameters
    ----------
    gains : NModeGains
        The normalised N-mode gains (one design, not a batch).
    design_modes : int
        Modes K of the design model.

    Returns
    -------
    dict
        ``{"family": "nmode", "design_modes": K, **gains.to_dict()}``.
    """
    return {"family": "nmode", "design_modes": int(design_modes), **gains.to_dict()}


def read_gains_json(path) -> Any:
    """The JSON value of a gains file (``--gains-file``), read once and decoded.

    Parameters
    ----------
    path : str or Path
        The JSON file.

    Returns
    -------
    Any
        The decoded JSON value.

    Raises
    ------
    ConfigError
        If the file is missing, unreadable or not JSON.
    """
    import json

    from microbeam.model.scenario import read_text_file

    text = read_text_file(path, "Gains file", "check the path passed to --gains-file")
    return decode_text(text, f"Gains file {str(path)!r}", json.loads, json.JSONDecodeError, "JSON",
                       "is nested too deeply to be a gains file; it must hold "
                       "{'abar': [a1, a2, a3], 'epsbar': e, 'omegabar': w}.")


def gains_family(path, data: Any) -> str:
    """The family a gains file's JSON names: ``"paper"`` (no ``"family"`` key) or ``"nmode"``.

    Parameters
    ----------
    path : str or Path
        The file, for the message.
    data : Any
        Its decoded JSON (:func:`read_gains_json`).

    Returns
    -------
    str
        ``"paper"`` (the one-mode gains of eq. 10) or ``"nmode"`` (docs/nmode.md).

    Raises
    ------
    ConfigError
        If ``"family"`` is given and is neither.
    """
    family = data.get("family", "paper") if isinstance(data, dict) else "paper"
    if family not in ("paper", "nmode"):
        raise ConfigError(f"Gains file {str(path)!r}: 'family' = {short_repr(family)} must be 'paper' "
                          f"(abar, epsbar, omegabar; the default) or 'nmode' (the N-mode CL of "
                          f"docs/nmode.md).")
    return family


def paper_gains_from_json(path, data: Any) -> Gains:
    """The paper's normalised gains (eqs. 10, 14, 20) from a gains file's decoded JSON.

    ``{"abar": [a1, a2, a3], "epsbar": e, "omegabar": w}``, or an object with such a
    ``"gains"`` entry (the JSON of ``microbeam tune --json`` and ``microbeam design --json``).

    Parameters
    ----------
    path : str or Path
        The file, for the messages.
    data : Any
        Its decoded JSON (:func:`read_gains_json`).

    Returns
    -------
    Gains
        The gains.

    Raises
    ------
    ConfigError
        If the JSON holds no valid gains.
    """
    if isinstance(data, dict) and isinstance(data.get("gains"), dict):
        data = data["gains"]
    keys = {"abar", "epsbar", "omegabar"}
    if isinstance(data, dict) and not keys <= set(data) and "kappabar" in data:
        raise ConfigError(
            f"Gains file {str(path)!r} holds N-mode gains (kappabar, ...) without 'family': 'nmode' and "
            f"'design_modes': K; add them (as `microbeam tune --design-modes K --gains-out` writes)."
        )
    if not isinstance(data, dict) or not keys <= set(data):
        raise ConfigError(
            f"Gains file {str(path)!r} must hold {{'abar': [a1, a2, a3], 'epsbar': e, 'omegabar': w}} "
            f"(or an object with such a 'gains' entry, as `microbeam tune --json` prints)."
        )
    abar = data["abar"]
    if not isinstance(abar, list) or len(abar) != 3 or not all(
            isinstance(a, int | float) and not isinstance(a, bool) for a in abar):
        raise ConfigError(
            f"Gains file {str(path)!r}: 'abar' = {short_repr(abar)} must be a list of three numbers "
            f"[a1, a2, a3]."
        )
    for key in ("epsbar", "omegabar"):
        if not isinstance(data[key], int | float) or isinstance(data[key], bool):
            raise ConfigError(f"Gains file {str(path)!r}: {key!r} = {short_repr(data[key])} must be a "
                              f"number.")
    try:
        return Gains(abar=tuple(abar), epsbar=data["epsbar"], omegabar=data["omegabar"])
    except (ParameterError, TypeError) as exc:
        raise ConfigError(f"Gains file {str(path)!r}: {exc}") from None


def load_gains_file(path) -> Gains:
    """Read the paper's normalised gains from a JSON file (``--gains-file``, a sweep's ``[gains] file``).

    The file holds ``{"abar": [a1, a2, a3], "epsbar": e, "omegabar": w}``, or an object
    with such a ``"gains"`` entry -- the JSON that ``microbeam tune --json`` and
    ``microbeam design --json`` print, so tuned gains feed every other command. A file of the
    N-mode family (``"family": "nmode"``) is refused here: it is read by
    :func:`read_gains_file`.

    Parameters
    ----------
    path : str or Path
        The JSON file.

    Returns
    -------
    Gains
        The gains.

    Raises
    ------
    ConfigError
        If the file is missing, unreadable, not JSON, of the N-mode family, or has no valid gains.
    """
    data = read_gains_json(path)
    if gains_family(path, data) != "paper":
        raise ConfigError(
            f"Gains file {str(path)!r} holds N-mode gains (family 'nmode'), but only the one-mode CL "
            f"gains (abar, epsbar, omegabar) are read here (a sweep carries the one-mode law only); use "
            f"it with --gains-file of simulate, implement, spillover, robustness, design or certify."
        )
    return paper_gains_from_json(path, data)


def _nmode_gains_from_json(path, data: dict) -> NModeFileGains:
    """The N-mode gains of an ``"family": "nmode"`` object, every key checked (module docstring)."""
    allowed = ("family", "design_modes", *NMODE_GAIN_NAMES)
    unknown = [k for k in data if k not in allowed]
    if unknown:
        raise ConfigError(f"Gains file {str(path)!r}: unknown key {short_repr(unknown[0])} in an N-mode "
                          f"gains file; it holds exactly {', '.join(allowed)}.")
    missing = [k for k in allowed if k not in data]
    if missing:
        raise ConfigError(f"Gains file {str(path)!r}: the N-mode gains file lacks {', '.join(missing)}; it "
                          f"holds {', '.join(allowed)} (as `microbeam tune --design-modes K --gains-out` "
                          f"writes).")
    k = data["design_modes"]
    if not isinstance(k, int) or isinstance(k, bool) or not 2 <= k <= MAX_MODES:
        raise ConfigError(f"Gains file {str(path)!r}: 'design_modes' = {short_repr(k)} must be an integer "
                          f"from 2 to {MAX_MODES} (one mode is the paper's family: abar, epsbar, omegabar).")
    for name in NMODE_GAIN_NAMES:
        v = data[name]
        if not isinstance(v, int | float) or isinstance(v, bool):
            raise ConfigError(f"Gains file {str(path)!r}: {name!r} = {short_repr(v)} must be a number "
                              f"(one design, not a list).")
    try:
        gains = NModeGains(**{n: float(data[n]) for n in NMODE_GAIN_NAMES})
    except (ParameterError, TypeError) as exc:
        raise ConfigError(f"Gains file {str(path)!r}: {exc}") from None
    return NModeFileGains(gains=gains, design_modes=k)


def read_gains_file(path) -> Gains | NModeFileGains:
    """Read a gains file of either family (``--gains-file``), every key checked before any work.

    Parameters
    ----------
    path : str or Path
        The JSON file (module docstring).

    Returns
    -------
    Gains or NModeFileGains
        The paper's one-mode gains, or the N-mode gains with their design-model mode count.

    Raises
    ------
    ConfigError
        If the file is missing, unreadable, not JSON, names an unknown family, or its keys are
        not those of its family (unknown, missing or of the wrong type or length).
    """
    data = read_gains_json(path)
    if gains_family(path, data) == "nmode":
        return _nmode_gains_from_json(path, data)
    return paper_gains_from_json(path, data)
