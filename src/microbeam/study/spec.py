"""The study file: a device, its uncertainty, the plant it is, the hardware it runs on (docs/study.md).

A study file is a scenario file (``[device]``, ``[model]``: :mod:`microbeam.model.scenario`, the
same keys and units as every command's ``--config``) with four more tables::

    [device]                      # the device (Table 1 where left out), damping included
    [model]                       # the truth plant the controller will drive
    modes = 4
    kinetics = "full"
    nonlinearity = "inextensible"

    [uncertainty]                 # relative changes p = p0 (1 + delta), eq. (28)
    length = [-0.1, 0.1]

    [hardware]                    # what the controller runs on
    tau_max = "100 pN*m"          # actuator limit
    sample_rate = "2 MHz"         # the rate it will run at
    delay_samples = 1             # computation delay
    observer = "none"             # none (full state), kalman or luenberger
    sensors = ["hub", "tip"]      # what an observer reads
    noise = "default"             # noise spec of `microbeam implement --noise`
    min_disk_margin = 0.1         # optional margin floors
    min_delay_margin = "0.2 us"

    [initial]
    deflection = "1e-7 m"         # q_1(0) of the peak torque and of the confirmation

    [design]
    designs = ["paper", "tuned", "lqr", "robust"]
    seed = 0
    restarts = 3
    maxiter = 150
    proof_boxes = 64
    horizon_periods = 30          # nonlinear confirmation, periods of the first locked mode
    torque_headroom = 0.05        # designs get 95 % of tau_max on the linearised sampled model

:func:`load_study` validates all of it before any work starts: every bad value is one
:class:`~microbeam.errors.ConfigError` line naming the key, the value and a fix.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from microbeam.control.tune.uncertainty import UncertaintySet, parse_uncertainty
from microbeam.errors import ConfigError, MicrobeamError, check_sections, short_repr
from microbeam.implement.implementation import Implementation
from microbeam.model.params import Device
from microbeam.model.scenario import (
    parse_quantity,
    parse_toml,
    read_text_file,
    scenario_from_dict,
)
from microbeam.model.spec import ModelSpec

__all__ = ["DESIGNS", "StudySpec", "load_study", "study_from_dict"]

#: The designs a study can compare: the paper's defaults, the tuned CL, LQR at the torque budget
#: and the robust static state feedback (:mod:`microbeam.control.robust`).
DESIGNS: tuple[str, ...] = ("paper", "tuned", "lqr", "robust")

_SECTIONS = {"device", "model", "uncertainty", "hardware", "initial", "design"}
_HARDWARE = {"tau_max": "N*m", "sample_rate": "Hz", "delay_samples": "", "observer": "", "sensors": "",
             "noise": "", "min_disk_margin": "", "min_delay_margin": "s"}
_DESIGN = {"designs", "seed", "restarts", "maxiter", "proof_boxes", "horizon_periods", "grid",
           "torque_headroom"}


@dataclass(frozen=True)
class StudySpec:
    """A validated study (see the module docstring).

    Attributes
    ----------
    source : str
        The file (or ``"<dict>"``).
    hash : str
        SHA-256 of the canonical JSON of the resolved study (every value, defaults included, and the
        package version): a resumed study must have the same.
    device : Device
        The nominal device (SI).
    plant : ModelSpec
        The truth plant: modes, theory, kinetics, nonlinearity, clamp.
    uncertainty : UncertaintySet
        The set of relative changes (eq. 28).
    hardware : Implementation
        Sample rate, delay, observer, sensors, noise and the torque limit ``tau_max`` [N m].
    min_disk_margin : float or None
        Floor on the balanced disk margin at the plant input [-].
    min_delay_margin : float or None
        Floor on the delay margin at the plant input [s].
    initial_deflection : float
        q_1(0) [m].
    designs : tuple of str
        The designs compared (:data:`DESIGNS`; ``tuned`` always included).
    seed, restarts, maxiter, proof_boxes : int
        Search seed, restarts and generations; sub-box budget of the proof.
    horizon_periods : float
        Horizon of the nonlinear confirmation [periods of the first locked mode].
    grid : int or None
        Points per axis of the sampled certificate's grid (default: that of the tuning certificate).
    torque_headroom : float
        Share of ``tau_max`` kept in reserve by every design of the study (default 0.05): the
        designs are given the budget ``(1 - torque_headroom) tau_max`` on the linearised sampled
        model, and the saturated nonlinear run checks the real peak against ``tau_max``.
    """

    source: str
    hash: str
    device: Device
    plant: ModelSpec
    uncertainty: UncertaintySet
    hardware: Implementation
    min_disk_margin: float | None
    min_delay_margin: float | None
    initial_deflection: float
    designs: tuple[str, ...]
    seed: int
    restarts: int
    maxiter: int
    proof_boxes: int
    horizon_periods: float
    grid: int | None
    torque_headroom: float = 0.05

    @property
    def tau_max(self) -> float:
        """The actuator limit [N m]."""
        return float(self.hardware.tau_max)

    @property
    def torque_budget(self) -> float:
        """The peak torque every design is given [N m]: ``(1 - torque_headroom) tau_max``."""
        return (1.0 - self.torque_headroom) * self.tau_max

    def to_dict(self) -> dict:
        """JSON-friendly description (the ``study`` block of ``study.json``)."""
        hw = self.hardware
        return {
            "file": self.source,
            "hash": self.hash,
            "device": self.device.to_dict(),
            "uncertainty": self.uncertainty.to_dict(),
            "plant": {"n_modes": self.plant.n_modes, "theory": str(self.plant.theory),
                      "kinetics": str(self.plant.kinetics), "nonlinearity": str(self.plant.nonlinearity),
                      "clamp": str(self.plant.clamp),
                      "damping_ratio": float(getattr(self.device, "damping_ratio", 0.0))},
            "hardware": {"tau_max_N_m": hw.tau_max, "sample_rate_hz": hw.rate_hz, "delay_samples": hw.delay,
                         "delay_s": hw.delay_s, "observer": hw.observer, "sensors": list(hw.sensors),
                         "noise": None if hw.noise is None else hw.noise.to_dict(),
                         "min_disk_margin": self.min_disk_margin,
                         "min_delay_margin_s": self.min_delay_margin},
            "initial_deflection_m": self.initial_deflection,
            "designs": list(self.designs),
            "search": {"seed": self.seed, "restarts": self.restarts, "maxiter": self.maxiter,
                       "proof_boxes": self.proof_boxes, "grid": self.grid},
            "horizon_periods": self.horizon_periods,
            "torque_headroom": self.torque_headroom,
            "torque_budget_N_m": self.torque_budget,
        }


def load_study(path: str | Path) -> StudySpec:
    """Read and validate a study file.

    Parameters
    ----------
    path : str or Path
        The TOML file.

    Returns
    -------
    StudySpec
        The study.

    Raises
    ------
    ConfigError
        A missing file, invalid TOML, an unknown table or key, or a bad value (one line).
    """
    text = read_text_file(path, "Study file", "check the path passed to `microbeam study`")
    return study_from_dict(parse_toml(text, f"Study file {str(path)!r}"), source=str(path))


def _table(data: dict, name: str, source: str) -> dict:
    t = data.get(name, {})
    if not isinstance(t, dict):
        raise ConfigError(f"{source}: '{name}' must be a table ([{name}]), got {short_repr(t)}.")
    return t


def _unknown(table: dict, allowed, name: str, source: str) -> None:
    bad = sorted(set(table) - set(allowed))
    if bad:
        raise ConfigError(f"{source}: unknown key(s) {[name + '.' + k for k in bad]}; valid keys are "
                          f"{sorted(allowed)}.")


def _count(table: dict, key: str, default: int, minimum: int, source: str) -> int:
    v = table.get(key, default)
    if isinstance(v, bool) or not isinstance(v, int) or v < minimum:
        raise ConfigError(f"{source}: design.{key} = {short_repr(v)} must be a whole number >= {minimum}.")
    return v


def _uncertainty(table: dict, source: str) -> UncertaintySet:
    if not table:
        raise ConfigError(f"{source}: [uncertainty] is empty; give at least one relative range, e.g. "
                          f"length = [-0.1, 0.1].")
    ranges = {}
    for name, rng in table.items():
        ok = isinstance(rng, list) and len(rng) == 2 and all(
            isinstance(x, int | float) and not isinstance(x, bool) for x in rng)
        if not ok:
            raise ConfigError(f"{source}: uncertainty.{name} = {short_repr(rng)} must be [lo, hi] (relative "
                              f"changes, eq. 28), e.g. [-0.1, 0.1].")
        ranges[name] = (float(rng[0]), float(rng[1]))
    try:
        return parse_uncertainty(ranges)
    except MicrobeamError as exc:
        raise ConfigError(f"{source}: [uncertainty]: {exc}") from None


def _hardware(table: dict, source: str) -> tuple[Implementation, float | None, float | None]:
    _unknown(table, _HARDWARE, "hardware", source)
    for key in ("tau_max", "sample_rate"):
        if key not in table:
            raise ConfigError(f"{source}: hardware.{key} is missing; a study needs the actuator limit "
                              f"(tau_max = \"100 pN*m\") and the rate it runs at (sample_rate = \"2 MHz\").")
    q = {k: parse_quantity(table[k], u, key=f"hardware.{k}") for k, u in _HARDWARE.items()
         if u and k in table}
    delay = table.get("delay_samples", 0)
    if isinstance(delay, bool) or not isinstance(delay, int | float) or not math.isfinite(delay) or delay < 0:
        raise ConfigError(f"{source}: hardware.delay_samples = {short_repr(delay)} must be a number >= 0 "
                          f"(samples of computation delay).")
    sensors = table.get("sensors", ["hub", "tip"])
    if isinstance(sensors, str):
        sensors = [s.strip() for s in sensors.split(",")]
    if not isinstance(sensors, list) or not all(isinstance(s, str) for s in sensors):
        raise ConfigError(f"{source}: hardware.sensors = {short_repr(sensors)} must be a list of names, "
                          f"e.g. [\"hub\", \"tip\"].")
    noise = table.get("noise")
    try:
        from microbeam.implement.noisespec import NoiseSpec

        hw = Implementation(rate_hz=q["sample_rate"], delay_samples=float(delay), sensors=tuple(sensors),
                            observer=str(table.get("observer", "none")),
                            noise=None if noise is None else NoiseSpec.parse(str(noise)),
                            tau_max=q["tau_max"])
    except MicrobeamError as exc:
        raise ConfigError(f"{source}: [hardware]: {exc}") from None
    floors = []
    for key in ("min_disk_margin", "min_delay_margin"):
        v = q.get(key) if key == "min_delay_margin" else table.get(key)
        if v is not None and (isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v)
                              or v <= 0):
            raise ConfigError(f"{source}: hardware.{key} = {short_repr(table[key])} must be a number > 0.")
        floors.append(None if v is None else float(v))
    return hw, floors[0], floors[1]


def study_from_dict(data: dict[str, Any], *, source: str = "<dict>") -> StudySpec:
    """Validate the parsed tables of a study file (see :func:`load_study`).

    Parameters
    ----------
    data : dict
        The parsed TOML document.
    source : str
        Name used in error messages.

    Returns
    -------
    StudySpec
        The study.
    """
    check_sections(data, _SECTIONS, source)
    scenario = scenario_from_dict({k: data[k] for k in ("device", "model") if k in data}, source=source)
    plant = scenario.model_spec()
    unc = _uncertainty(_table(data, "uncertainty", source), source)
    hw, disk, delay_margin = _hardware(_table(data, "hardware", source), source)
    initial = _table(data, "initial", source)
    _unknown(initial, {"deflection"}, "initial", source)
    q0 = parse_quantity(initial.get("deflection", 1e-7), "m", key="initial.deflection")
    if q0 == 0 or not math.isfinite(q0):
        raise ConfigError(f"{source}: initial.deflection = {short_repr(initial.get('deflection'))} must be "
                          f"finite and nonzero, e.g. \"1e-7 m\".")
    design = _table(data, "design", source)
    _unknown(design, _DESIGN, "design", source)
    designs = design.get("designs", list(DESIGNS))
    if not isinstance(designs, list) or not designs or any(d not in DESIGNS for d in designs):
        raise ConfigError(f"{source}: design.designs = {short_repr(designs)} must list some of "
                          f"{list(DESIGNS)}.")
    designs = tuple(dict.fromkeys(["tuned", *designs]))
    horizon = design.get("horizon_periods", 30)
    if isinstance(horizon, bool) or not isinstance(horizon, int | float) or not 0 < horizon <= 1e4:
        raise ConfigError(f"{source}: design.horizon_periods = {short_repr(horizon)} must lie in (0, 1e4] "
                          f"(periods of the first locked mode).")
    headroom = design.get("torque_headroom", 0.05)
    if isinstance(headroom, bool) or not isinstance(headroom, int | float) or not 0 <= headroom < 1:
        raise ConfigError(f"{source}: design.torque_headroom = {short_repr(headroom)} must lie in [0, 1) "
                          f"(the share of tau_max kept in reserve, e.g. 0.05).")
    grid = design.get("grid")
    if grid is not None:
        grid = _count(design, "grid", 0, 2, source)
    spec = StudySpec(
        source=source, hash="", device=scenario.device,
        plant=plant, uncertainty=unc, hardware=hw, min_disk_margin=disk, min_delay_margin=delay_margin,
        initial_deflection=q0, designs=designs, seed=_count(design, "seed", 0, 0, source),
        restarts=_count(design, "restarts", 3, 1, source), maxiter=_count(design, "maxiter", 150, 1, source),
        proof_boxes=_count(design, "proof_boxes", 64, 1, source), horizon_periods=float(horizon), grid=grid,
        torque_headroom=float(headroom),
    )
    from microbeam import __version__
    from microbeam.io import to_jsonable

    resolved = {k: v for k, v in spec.to_dict().items() if k not in ("file", "hash")}
    canonical = json.dumps(to_jsonable({"microbeam": __version__, **resolved}), sort_keys=True)
    return replace(spec, hash=hashlib.sha256(canonical.encode()).hexdigest())
