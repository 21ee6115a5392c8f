"""The scenario part of a sweep spec (:mod:`microbeam.sweep.spec.reader`): its plant model and nominal device.

A sweep spec is a scenario plus its dimensions. Its scenario part is read by the scenario reader
itself (:func:`microbeam.model.scenario.scenario_from_dict`, the reader of every command's
``--config``), so the keys, units, defaults and checks are the same:

* ``[model]``: the scenario's model keys (``modes``, ``theory``, ``kinetics``, ``nonlinearity``,
  ``clamp``) of the simulated plant. ``[plant]`` is its older spelling (with ``n_modes`` the older
  name of ``modes``) and is still read; giving both is an error.
* the nominal device: the quantity strings of ``[device]`` (``length = "450 um"``, the scenario's
  keys and units, ``quality_factor`` included), and the keys of ``[nominal]``, the older spelling
  (which, like a scenario file, also reads plain numbers as SI). A key given in both is an error.
  Tables and plain numbers under ``[device]`` are relative changes (dimensions, as before).
* ``[sweep] scenario = "file.toml"``: a scenario file (relative to the spec) used as the base; the
  spec's own ``[model]`` keys and nominal device keys override the file's, key by key.

Keys left out everywhere keep the scenario defaults (Table 1, the paper's model with one mode).
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path
from typing import Any

from microbeam.errors import MicrobeamError
from microbeam.model.params import PARAMETER_NAMES, TABLE1, Device
from microbeam.model.scenario import parse_toml, read_text_file, scenario_from_dict
from microbeam.model.spec import ModelSpec
from microbeam.sweep.spec.values import SpecError, fail, read_integer

__all__ = ["MAX_MODES", "device_nominal_keys", "read_base"]

#: Most plant modes a sweep takes.
MAX_MODES = 20
_SOURCE = "<sweep spec>"  # the scenario reader's message prefix, stripped again
_DAMPING = ("damping_ratio", "quality_factor")


def device_nominal_keys(table: dict[str, Any]) -> dict[str, Any]:
    """The nominal-value entries of a spec's ``[device]`` table.

    Parameters
    ----------
    table : dict
        The ``[device]`` table as read from the TOML.

    Returns
    -------
    dict
        Its quantity strings of a device parameter (``length = "450 um"``) and its ``quality_factor``
        (never a relative change). Tables, plain numbers and ``target`` are the dimensions'
        (relative changes p = p0 (1 + delta), eq. 28; :mod:`microbeam.sweep.spec.parse`).
    """
    return {k: v for k, v in table.items()
            if k == "quality_factor" or (k in PARAMETER_NAMES and isinstance(v, str))}


def read_base(data: dict[str, Any], scenario: Any, base_dir: Path | None, source: str,
              ) -> tuple[ModelSpec, Device]:
    """The plant's model spec and the nominal device of a spec (see the module docstring).

    Parameters
    ----------
    data : dict
        The spec's tables (as from :func:`tomllib.loads`), checked to be a table of sections.
    scenario : Any
        The value of ``[sweep] scenario`` (None: no scenario file).
    base_dir : Path or None
        Directory a relative scenario path is read from (None: the working directory).
    source : str
        The spec's name, for the deprecation warning.

    Returns
    -------
    tuple of ModelSpec and Device
        The plant (N modes, eqs. 1-4 or the variants of docs/high_fidelity.md) and the nominal device (SI).

    Raises
    ------
    SpecError
        An invalid key or value of ``[model]``/``[plant]``, ``[device]``/``[nominal]`` or the scenario
        file, both spellings of a table or of a key, or more than :data:`MAX_MODES` modes.
    """
    file_device, file_model = _scenario_file(scenario, base_dir)
    model, old = _model_table(data, source)
    own, origin = _nominal_tables(data)
    if any(k in own for k in _DAMPING):  # the spec's damping replaces the file's, in either spelling
        file_device = {k: v for k, v in file_device.items() if k not in _DAMPING}
    device = {**file_device, **own}
    try:
        parsed = scenario_from_dict({"device": device, "model": {**file_model, **model}}, source=_SOURCE)
    except MicrobeamError as exc:
        msg = str(exc).replace(f"{_SOURCE}: ", "", 1)
        if old:
            msg = msg.replace("model.", "plant.")
        for key, section in origin.items():
            msg = re.sub(rf"\bdevice\.{re.escape(key)}\b", f"{section}.{key}", msg)
        raise SpecError(msg) from None
    key = "plant.modes" if old else "model.modes"
    n_modes = read_integer(key, 1 if parsed.modes is None else parsed.modes, 1, MAX_MODES,
                           "give the number of plant modes N (the controller uses mode 1)")
    spec = parsed.model_spec(ModelSpec()).replace(n_modes=n_modes)
    return spec, parsed.device if device else TABLE1


def _scenario_file(raw: Any, base_dir: Path | None) -> tuple[dict[str, Any], dict[str, Any]]:
    """The ``[device]`` and ``[model]`` tables of ``[sweep] scenario`` (checked by the scenario reader)."""
    if raw is None:
        return {}, {}
    if not isinstance(raw, str) or not raw:
        fail(f'sweep.scenario = {raw!r} must be the path of a scenario TOML file (the --config of every '
             f'command), e.g. scenario = "device.toml".')
    path = Path(raw)
    if not path.is_absolute() and base_dir is not None:
        path = base_dir / path
    try:
        text = read_text_file(path, "Scenario file", "check sweep.scenario (relative to the spec)")
        tables = parse_toml(text, f"Scenario file {str(path)!r}")
        scenario_from_dict(tables, source=f"Scenario file {str(path)!r}")
    except MicrobeamError as exc:
        fail(f"sweep.scenario = {raw!r}: {exc}")
    return dict(tables.get("device", {})), dict(tables.get("model", {}))


def _model_table(data: dict[str, Any], source: str) -> tuple[dict[str, Any], bool]:
    """The plant's ``[model]`` keys, or those of the older ``[plant]`` (second value True)."""
    if "model" in data and "plant" in data:
        fail("[model] and [plant] both give the plant; keep [model] ([plant] is its older spelling).")
    if "plant" not in data:
        model = data.get("model", {})
        if not isinstance(model, dict):
            fail(f"[model] must be a table, got {model!r}; write it as a [model] section.")
        return model, False
    pl = dict(data["plant"])  # a table: checked with its keys by the parser
    if "n_modes" in pl:
        if "modes" in pl:
            fail("plant.modes and plant.n_modes both give the number of modes; keep plant.modes.")
        warnings.warn(f"{source}: plant.n_modes is the old name of plant.modes (the scenario's key); "
                      f"write modes = {pl['n_modes']!r}.", DeprecationWarning, stacklevel=6)
        pl["modes"] = pl.pop("n_modes")
    return pl, True


def _nominal_tables(data: dict[str, Any]) -> tuple[dict[str, Any], dict[str, str]]:
    """The spec's nominal device keys (``[device]`` quantity strings and ``[nominal]``) and, for the
    messages, the section each came from."""
    nominal = data.get("nominal", {})
    if not isinstance(nominal, dict):
        fail(f"[nominal] must be a table, got {nominal!r}; write it as a [nominal] section.")
    table = data.get("device", {})
    device = device_nominal_keys(table) if isinstance(table, dict) else {}
    both = [k for k in device if k in nominal]
    if both:
        fail(f"device.{both[0]} = {device[both[0]]!r} and nominal.{both[0]} = {nominal[both[0]]!r} both give "
             f"the nominal {both[0]}; keep one ([nominal] is the older spelling of the nominal values of "
             f"[device]).")
    return {**nominal, **device}, {k: "nominal" for k in nominal}
