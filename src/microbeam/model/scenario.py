"""TOML scenario files with quantities in units, parsed with pint.

A scenario file describes the device (and, optionally, the model options)::

    [device]
    length = "500 um"
    width = "30 um"
    thickness = "3 um"
    youngs_modulus = "107 GPa"
    density = "2330 kg/m^3"
    hub_inertia = "2.6e-5 kg*um^2"
    length_scale = "0 um"
    poisson_ratio = 0.27

    [model]
    modes = 1
    theory = "paper"

Keys left out keep the Table 1 values. Plain numbers are read as SI. Structural damping of the
beam modes is ``damping_ratio = 5e-4`` (zeta) or ``quality_factor = 1000`` (zeta = 1 / (2 Q)), not
both; default none.
Unknown keys, wrong dimensions ("500 kg" for a length), non-finite or
out-of-range values and missing files raise :class:`ConfigError` or
:class:`UnitError` naming the key, the value and the rule.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

from microbeam.errors import ConfigError, ParameterError, UnitError, check_sections, decode_text, short_repr
from microbeam.model.params import TABLE1, Device
from microbeam.model.plausibility import check_plausible_device
from microbeam.model.spec import Choice, Clamp, Kinetics, ModelSpec, Nonlinearity, Theory

__all__ = ["Scenario", "load_config", "parse_quantity", "read_text_file", "scenario_from_dict"]


@lru_cache(maxsize=1)
def _registry():
    import pint

    return pint.UnitRegistry()


def parse_quantity(text: str | float | int, unit: str, *, key: str = "value") -> float:
    """Parse a quantity such as ``"500 um"`` and return its magnitude in ``unit`` (SI).

    Parameters
    ----------
    text : str or float
        The quantity, e.g. ``"107 GPa"``; a bare number is taken to be in ``unit``.
    unit : str
        Target unit (pint syntax), e.g. ``"m"`` or ``"kg*m^2"``.
    key : str, optional
        Name of the setting, used in error messages.

    Returns
    -------
    float
        The magnitude in ``unit``.

    Raises
    ------
    UnitError
        If the quantity cannot be parsed or has the wrong dimension.
    """
    if isinstance(text, bool):
        raise UnitError(f"{key} = {text!r} is a boolean; give a quantity such as '1 {unit}'.")
    if isinstance(text, str) and len(text) > _MAX_QUANTITY_CHARS:
        raise UnitError(f"{key} = {text[:20]!r}... is {len(text)} characters long, not a quantity; "
                        f"write it like '1.5 {unit}'.")
    if isinstance(text, int | float):
        value = float(text)
    elif isinstance(text, str):
        ureg = _registry()
        import pint

        if "," in text:
            # pint drops commas ("3,5 um" would silently read as 35 um): refuse them.
            raise UnitError(
                f"{key} = {text!r} contains a comma; write decimals with a point and no "
                f"thousands separators, like '1.5 {unit}'."
            )
        try:
            q = ureg.Quantity(text)
        except Exception as exc:  # pint's parser also leaks AssertionError, TokenError, ...
            raise UnitError(
                f"{key} = {text!r} is not a quantity pint understands ({short_repr(exc, 80)}); "
                f"write it like '1.5 {unit}'."
            ) from None
        if isinstance(q, int | float):
            value = float(q)
        else:
            try:
                value = float(q.to(unit).magnitude)
            except pint.errors.DimensionalityError:
                raise UnitError(
                    f"{key} = {text!r} has dimension {q.dimensionality} but {key} needs the "
                    f"dimension of {unit!r} ({ureg.Quantity(1, unit).dimensionality}); "
                    f"write it like '1.5 {unit}'."
                ) from None
    else:
        raise UnitError(f"{key} = {text!r} must be a string with units or a number.")
    if not math.isfinite(value):
        raise UnitError(f"{key} = {short_repr(text, 40)} is not finite; give a finite quantity.")
    return value


#: A quantity longer than this is refused before pint parses it (a 5 MB number hung pint).
_MAX_QUANTITY_CHARS = 100


@dataclass(frozen=True)
class Scenario:
    """A parsed scenario file.

    Attributes
    ----------
    device : Device
        The device (SI).
    modes : int or None
        ``[model] modes`` if given.
    theory : Theory or None
        ``[model] theory`` if given.
    source : str
        Path of the file, or ``"<defaults>"``.
    kinetics : Kinetics or None
        ``[model] kinetics`` if given (``paper``, ``conventional``, ``full``).
    nonlinearity : Nonlinearity or None
        ``[model] nonlinearity`` if given (``stretching``, ``inextensible``, ``linear``).
    clamp : Clamp or None
        ``[model] clamp`` if given (``natural``, ``kong``).
    """

    device: Device
    modes: int | None = None
    theory: Theory | None = None
    source: str = "<defaults>"
    kinetics: Kinetics | None = None
    nonlinearity: Nonlinearity | None = None
    clamp: Clamp | None = None

    def model_spec(self, defaults: ModelSpec | None = None, *, n_modes: int | None = None,
                   theory: str | None = None, kinetics: str | None = None, nonlinearity: str | None = None,
                   clamp: str | None = None) -> ModelSpec:
        """The model a command runs: each field from its flag, else this file, else ``defaults``.

        This is the one statement of the precedence "flag > file > default" of every command
        (docs/cli.md); a flag left out is ``None``.

        Parameters
        ----------
        defaults : ModelSpec, optional
            The values where neither a flag nor the file gives one; default ``ModelSpec()`` (the
            paper's model, eqs. 1-4). ``spinup`` passes its own (docs/cli.md, "Defaults").
        n_modes, theory, kinetics, nonlinearity, clamp : optional
            The flags (``--modes``, ``--theory``, ``--kinetics``, ``--nonlinearity``, ``--clamp``);
            an invalid value is refused naming its flag.

        Returns
        -------
        ModelSpec
            The validated spec.
        """
        base = ModelSpec() if defaults is None else defaults
        flags = {"n_modes": n_modes, "theory": theory, "kinetics": kinetics, "nonlinearity": nonlinearity,
                 "clamp": clamp}
        file = {"n_modes": self.modes, "theory": self.theory, "kinetics": self.kinetics,
                "nonlinearity": self.nonlinearity, "clamp": self.clamp}
        kinds = {"theory": Theory, "kinetics": Kinetics, "nonlinearity": Nonlinearity, "clamp": Clamp}
        chosen = {}
        for name, flag in flags.items():
            if flag is not None and name in kinds:
                flag = kinds[name].parse(flag, f"--{name}")
            value = flag if flag is not None else file[name]
            if value is not None:
                chosen[name] = value
        return base.replace(**chosen) if chosen else base


_DEVICE_UNITS = Device.units()
_POSITIVE = {"length", "width", "thickness", "youngs_modulus", "density", "hub_inertia"}
_SECTIONS = {"device", "model"}
_MODEL_KEYS = {"modes", "theory", "kinetics", "nonlinearity", "clamp"}


def _damping_from_quality(raw: Any, both: bool, source: str) -> float:
    """The damping ratio zeta = 1 / (2 Q) of ``[device] quality_factor = Q`` (checked: Q > 0.5, alone)."""
    if both:
        raise ConfigError(f"{source}: device.damping_ratio and device.quality_factor are both given; "
                          "give one of them (zeta = 1 / (2 Q)).")
    q = parse_quantity(raw, "1", key="device.quality_factor")
    if not q > 0.5:
        raise ConfigError(f"{source}: device.quality_factor = {raw!r} must be > 0.5 (an underdamped beam, "
                          "zeta = 1 / (2 Q) < 1); MEMS beams have Q of 1e2 to 1e4.")
    return 1.0 / (2.0 * q)


def load_config(path: str | Path | None) -> Scenario:
    """Read a TOML scenario file (see the module docstring).

    Parameters
    ----------
    path : str or Path or None
        File to read; ``None`` gives the Table 1 defaults.

    Returns
    -------
    Scenario
        The scenario.

    Raises
    ------
    ConfigError
        Missing or unreadable file, invalid TOML, unknown section or key.
    UnitError
        A quantity with the wrong dimension, non-finite or non-positive.
    """
    if path is None:
        return Scenario(device=TABLE1)
    text = read_text_file(path, "Config file", "check the path passed to --config")
    return scenario_from_dict(parse_toml(text, f"Config file {str(path)!r}"), source=str(path))


def parse_toml(text: str, what: str) -> dict[str, Any]:
    """Parse a TOML document; every failure is one :class:`ConfigError` line (see
    :func:`~microbeam.errors.decode_text`).

    Parameters
    ----------
    text, what : str
        The document, and what it is for the message (e.g. ``"Config file 'a.toml'"``).

    Returns
    -------
    dict
        The tables.
    """
    return decode_text(text, what, tomllib.loads, tomllib.TOMLDecodeError, "TOML",
                       "nests arrays or tables too deeply to be read; a scenario or sweep spec "
                       "needs at most a few levels.")


def read_text_file(path: str | Path, what: str, hint: str) -> str:
    """Read a UTF-8 text file, or raise :class:`ConfigError` saying why it cannot be read.

    Parameters
    ----------
    path : str or Path
        The file.
    what : str
        What the file is, for the message (e.g. ``"Config file"``).
    hint : str
        How to fix a missing file (e.g. ``"check the path passed to --config"``).

    Returns
    -------
    str
        The text.
    """
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"{what} {str(p)!r} does not exist or is not a file; {hint}.")
    try:
        return p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{what} {str(p)!r} cannot be read ({exc}); check its permissions and "
                          f"encoding.") from None


def scenario_from_dict(data: dict[str, Any], *, source: str = "<dict>") -> Scenario:
    """Build a :class:`Scenario` from the parsed TOML tables (see :func:`load_config`).

    Parameters
    ----------
    data : dict
        The parsed TOML document.
    source : str
        Name used in error messages.

    Returns
    -------
    Scenario
        The scenario.
    """
    check_sections(data, _SECTIONS, source)
    dev = data.get("device", {})
    if not isinstance(dev, dict):
        raise ConfigError(f"{source}: 'device' must be a table ([device]).")
    values: dict[str, float] = {}
    dev = dict(dev)
    quality = dev.pop("quality_factor", None)
    if quality is not None:
        values["damping_ratio"] = _damping_from_quality(quality, "damping_ratio" in dev, source)
    for key, raw in dev.items():
        if key not in _DEVICE_UNITS:
            raise ConfigError(
                f"{source}: unknown key device.{key} = {raw!r}; valid keys are "
                f"{', '.join(_DEVICE_UNITS)}, quality_factor."
            )
        value = parse_quantity(raw, _DEVICE_UNITS[key], key=f"device.{key}")
        if key in _POSITIVE and value <= 0:
            raise UnitError(f"{source}: device.{key} = {raw!r} must be positive.")
        values[key] = value
    try:
        device = TABLE1.replace(**values)
        check_plausible_device(device)
    except ParameterError as exc:
        raise UnitError(f"{source}: {exc}") from None
    model = data.get("model", {})
    if not isinstance(model, dict):
        raise ConfigError(f"{source}: 'model' must be a table ([model]).")
    unknown = sorted(set(model) - _MODEL_KEYS)
    if unknown:
        raise ConfigError(
            f"{source}: unknown key(s) {['model.' + k for k in unknown]}; valid keys are "
            f"{sorted(_MODEL_KEYS)}."
        )
    modes = model.get("modes")
    if modes is not None and (isinstance(modes, bool) or not isinstance(modes, int) or modes < 1):
        raise ConfigError(f"{source}: model.modes = {modes!r} must be a positive integer.")
    choices: dict[str, Choice | None] = {}
    kinds: dict[str, type[Choice]] = {"theory": Theory, "kinetics": Kinetics, "nonlinearity": Nonlinearity,
                                      "clamp": Clamp}
    for key, kind in kinds.items():
        value = model.get(key)
        try:
            choices[key] = None if value is None else kind.parse(value, f"model.{key}")
        except ParameterError as exc:
            raise ConfigError(f"{source}: {exc}") from None
    return Scenario(device=device, modes=modes, source=source, **choices)
