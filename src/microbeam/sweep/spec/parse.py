"""Reading a sweep spec (:mod:`microbeam.sweep.spec.reader`): TOML text or tables to a :class:`SweepSpec`.

Checks the sections and keys, converts units to SI, fills in the defaults and
builds the dimensions in :data:`~microbeam.sweep.spec.reader.DIMENSION_ORDER`. Every
refusal is a :class:`~microbeam.errors.ConfigError` prefixed with the source.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any

from microbeam.control.gains import DEFAULT_GAINS
from microbeam.control.gains_file import load_gains_file
from microbeam.errors import ConfigError, MicrobeamError
from microbeam.integrate.options import DEFAULT_OPTIONS, SolverOptions
from microbeam.model.params import PARAMETER_NAMES
from microbeam.sweep.spec.base import device_nominal_keys, read_base
from microbeam.sweep.spec.dimension import Dimension, check_target, delta_check, gain_check, parse_dimension
from microbeam.sweep.spec.schema import (
    DEFAULT_SWEEP_METHOD,
    GAIN_NAMES,
    INITIAL_NAMES,
    SWEEP_DEVICES,
    SWEEP_METHODS,
    SweepSpec,
)
from microbeam.sweep.spec.values import SpecError, check_table, fail, read_integer, read_quantity

__all__ = ["load_spec", "spec_from_dict", "spec_from_toml"]

_MAX_SAMPLES = 10**10
_MAX_CHUNK = 10**6
_MAX_COARSE = 100_000
_MAX_MODES = 20
_SECTIONS = ("sweep", "model", "plant", "nominal", "horizon", "solver", "gains", "device", "initial")
_SECTION_KEYS: dict[str, tuple[str, ...]] = {  # [model] and [nominal]: the scenario reader's keys (base.py)
    "sweep": ("design", "samples", "seed", "chunk_size", "scenario"),
    "plant": ("modes", "n_modes", "theory", "kinetics", "nonlinearity", "clamp"),
    "horizon": ("t_end", "periods"),
    "solver": ("rtol", "atol", "settling_band", "coarse_points", "max_steps", "bound", "method",
               "steps_per_period", "device"),
    "gains": (*GAIN_NAMES, "file"),
    "device": ("target", *PARAMETER_NAMES, "quality_factor"),
    "initial": INITIAL_NAMES,
}
_DEFAULT_GAINS = dict(
    zip(GAIN_NAMES, (*DEFAULT_GAINS.abar, DEFAULT_GAINS.epsbar, DEFAULT_GAINS.omegabar), strict=True)
)  # the defaults of a [gains] table
_INITIAL_UNITS = {"q_f0": "m", "q_theta0": "rad"}
_DEFAULT_INITIAL = {"q_f0": 1e-7, "q_theta0": 0.0}


def load_spec(path: str | Path) -> SweepSpec:
    """Read and validate a sweep spec file (see :mod:`microbeam.sweep.spec.reader`).

    Parameters
    ----------
    path : str or Path
        The TOML file.

    Returns
    -------
    SweepSpec
        The parsed spec.

    Raises
    ------
    ConfigError
        Missing or unreadable file, invalid TOML, unknown key or invalid value.
    """
    from microbeam.model.scenario import read_text_file

    text = read_text_file(path, "Sweep spec", "check the SPEC path")
    return spec_from_toml(text, source=str(path), base_dir=Path(path).parent)


def spec_from_toml(text: str, *, source: str = "<string>", base_dir: str | Path | None = None) -> SweepSpec:
    """Parse a sweep spec from TOML text (see :func:`load_spec`).

    Parameters
    ----------
    text : str
        The TOML text.
    source : str, optional
        Name used in error messages.
    base_dir : str or Path, optional
        Directory a relative ``[gains] file`` is read from (default the working directory).

    Returns
    -------
    SweepSpec
        The parsed spec.

    Raises
    ------
    ConfigError
        Invalid TOML, unknown key or invalid value.
    """
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{source}: not valid TOML ({exc}); fix the syntax.") from None
    except (RecursionError, ValueError):  # nesting beyond the recursion limit, a 5 MB integer
        from microbeam.model.scenario import parse_toml

        data = parse_toml(text, source)  # raises its one-line ConfigError
    return spec_from_dict(data, source=source, text=text, base_dir=base_dir)


def spec_from_dict(data: dict[str, Any], *, source: str = "<dict>", text: str = "",
                   base_dir: str | Path | None = None) -> SweepSpec:
    """Build a :class:`SweepSpec` from parsed TOML tables.

    Parameters
    ----------
    data : dict
        The tables (as from :func:`tomllib.loads`).
    source : str, optional
        Name used in error messages.
    text : str, optional
        Original text, stored beside the spec.
    base_dir : str or Path, optional
        Directory a relative ``[gains] file`` is read from (default the working directory).

    Returns
    -------
    SweepSpec
        The parsed spec.

    Raises
    ------
    ConfigError
        Unknown section or key, or invalid value (the message names key, value, rule and fix).
    """
    try:
        return _parse(data, source, text, None if base_dir is None else Path(base_dir))
    except SpecError as exc:
        raise ConfigError(f"{source}: {exc}") from None


def _parse(data: dict[str, Any], source: str, text: str, base_dir: Path | None) -> SweepSpec:
    if not isinstance(data, dict):
        fail(f"the spec must be a table of sections, got {type(data).__name__}.")
    unknown = [k for k in data if k not in _SECTIONS]
    if unknown:
        fail(f"unknown section [{unknown[0]}]; valid sections are {', '.join(f'[{s}]' for s in _SECTIONS)}.")
    tables = {s: check_table(s, data.get(s, {}), keys) for s, keys in _SECTION_KEYS.items()}

    sw = tables["sweep"]
    design = sw.get("design", "grid")
    if design not in ("grid", "random"):
        fail(f'sweep.design = {design!r} is not a valid design; use "grid" or "random".')
    if design == "grid":
        for k in ("samples", "seed"):
            if k in sw:
                fail(
                    f'sweep.{k} = {sw[k]!r} only applies to sweep.design = "random"; remove it '
                    f"(a grid has the product of the dimension sizes as its samples)."
                )
        seed = None
    else:
        if "samples" not in sw:
            fail("sweep.samples is missing; a random sweep needs samples = <number of samples >= 1>.")
        if "seed" not in sw:
            fail("sweep.seed is missing; a random sweep needs seed = <integer >= 0> to be reproducible.")
        seed = read_integer("sweep.seed", sw["seed"], 0, 2**63 - 1, "give a non-negative integer seed")
    chunk_size = read_integer(
        "sweep.chunk_size",
        sw.get("chunk_size", 1000),
        1,
        _MAX_CHUNK,
        "give the samples per committed chunk, e.g. 1000",
    )

    plant, nominal = read_base(data, sw.get("scenario"), base_dir, source)

    hz = tables["horizon"]
    given = [k for k in ("t_end", "periods") if k in hz]
    if len(given) != 1:
        fail(
            f'[horizon] must give exactly one of t_end (seconds, e.g. t_end = "0.6 ms") or periods '
            f"(periods 2 pi / omega_1 of the plant); found {given or 'none'}."
        )
    t_end = periods = None
    if "t_end" in hz:
        t_end = read_quantity("horizon.t_end", hz["t_end"], "s")
        if t_end <= 0:
            fail(f'horizon.t_end = {hz["t_end"]!r} must be > 0; give a positive horizon such as "0.6 ms".')
    else:
        periods = read_quantity("horizon.periods", hz["periods"], None)
        if periods <= 0:
            fail(f"horizon.periods = {periods!r} must be > 0; give a positive number of periods.")

    so = tables["solver"]
    rtol = read_quantity("solver.rtol", so.get("rtol", DEFAULT_OPTIONS.rtol), None)
    atol = read_quantity("solver.atol", so.get("atol", DEFAULT_OPTIONS.atol), None)
    band = read_quantity("solver.settling_band", so.get("settling_band", 1e-4), "rad")
    if band <= 0:
        fail(
            f'solver.settling_band = {so.get("settling_band")!r} must be > 0; give a band such as "1e-4 rad".'
        )
    coarse = so.get("coarse_points", 0)
    coarse = read_integer(
        "solver.coarse_points",
        coarse,
        0,
        _MAX_COARSE,
        "give 0 (no coarse trajectories) or the number of stored states k >= 2",
    )
    if coarse == 1:
        fail("solver.coarse_points = 1 is not allowed; give 0 (none) or k >= 2 (k points from 0 to t_end).")
    max_steps = read_integer(
        "solver.max_steps",
        so.get("max_steps", DEFAULT_OPTIONS.max_steps),
        1,
        10**9,
        "give the step budget per trajectory, e.g. 1000000",
    )
    bound = read_quantity("solver.bound", so.get("bound", DEFAULT_OPTIONS.bound), None)
    try:  # the one validator of solver options
        SolverOptions(rtol=rtol, atol=atol, max_steps=max_steps, bound=bound)
    except MicrobeamError as exc:
        fail(f"[solver]: {exc}")
    method, steps, device = _engine(so)

    dims: list[Dimension] = []
    gn = tables["gains"]
    defaults = _DEFAULT_GAINS if "file" not in gn else _gains_file(gn["file"], base_dir)
    for name in GAIN_NAMES:
        raw = gn.get(name, defaults[name])
        dims.append(parse_dimension(f"gains.{name}", raw, design=design, check=gain_check(name)))
    dv = tables["device"]
    default_target = dv.get("target", "plant")
    check_target("device", default_target)
    nominal_keys = device_nominal_keys(dv)
    for name in PARAMETER_NAMES:
        if name not in dv or name in nominal_keys:
            continue
        if getattr(nominal, name) == 0.0:
            fail(
                f"device.{name}: the nominal {name} is 0, so a relative change p0 (1 + delta) does "
                f'nothing; give a nonzero nominal value (a quantity string under [device], such as {name} = '
                f'"1e-3", or in [nominal]) or remove device.{name}.'
            )
        dims.append(
            parse_dimension(
                f"device.{name}",
                dv[name],
                design=design,
                device=True,
                default_target=default_target,
                check=delta_check,
            )
        )
    ini = tables["initial"]
    for name in INITIAL_NAMES:
        raw = ini.get(name, _DEFAULT_INITIAL[name])
        dims.append(parse_dimension(f"initial.{name}", raw, unit=_INITIAL_UNITS[name], design=design))

    if design == "grid":
        n_samples = math.prod(d.grid_values().size for d in dims)
        if n_samples > _MAX_SAMPLES:
            fail(
                f"the grid has {n_samples} samples, more than {_MAX_SAMPLES}; use fewer points "
                f"or a random sweep."
            )
    else:
        n_samples = read_integer(
            "sweep.samples", sw["samples"], 1, _MAX_SAMPLES, "give the number of random samples"
        )

    return SweepSpec(
        design=design,
        n_samples=n_samples,
        seed=seed,
        chunk_size=chunk_size,
        n_modes=plant.n_modes,
        theory=plant.theory,
        kinetics=plant.kinetics,
        nonlinearity=plant.nonlinearity,
        clamp=plant.clamp,
        nominal=nominal,
        t_end=t_end,
        periods=periods,
        rtol=rtol,
        atol=atol,
        settling_band=band,
        coarse_points=coarse,
        max_steps=max_steps,
        bound=bound,
        dimensions=tuple(dims),
        method=method,
        steps_per_period=steps,
        device=device,
        source=source,
        text=text,
    )


def _engine(so: dict[str, Any]) -> tuple[str, float | None, str]:
    """``solver.method``, ``solver.steps_per_period`` and ``solver.device``, checked."""
    method = so.get("method", DEFAULT_SWEEP_METHOD)
    if method not in SWEEP_METHODS:
        fail(f"solver.method = {method!r} is unknown; valid methods are {', '.join(SWEEP_METHODS)}.")
    steps = so.get("steps_per_period")
    if method == "rk4-fixed":
        steps = read_quantity("solver.steps_per_period", 40.0 if steps is None else steps, None)
        if not (math.isfinite(steps) and steps >= 4):
            fail(f"solver.steps_per_period = {steps!r} must be >= 4 (steps per period of the fastest mode).")
    elif steps is not None:
        fail('solver.steps_per_period only applies to solver.method = "rk4-fixed"; remove it or set the '
             "method.")
    device = so.get("device", "cpu")
    if device not in SWEEP_DEVICES:
        fail(f"solver.device = {device!r} is unknown; use one of {', '.join(SWEEP_DEVICES)}.")
    if device == "gpu" and method == "rk4-fixed":
        fail('solver.device = "gpu" runs the adaptive methods only; use method = "dopri5" or "dop853".')
    return method, steps, device


def _gains_file(raw: Any, base_dir: Path | None) -> dict[str, float]:
    """The gains of ``[gains] file`` (a JSON file of normalised gains, as ``microbeam tune --gains-out``
    writes: :func:`~microbeam.control.gains_file.load_gains_file`), by gain name; a relative path is read
    from ``base_dir`` (the spec's directory). Keys of ``[gains]`` beside it override its values."""
    if not isinstance(raw, str) or not raw:
        fail(f'gains.file = {raw!r} must be the path of a JSON gains file, e.g. file = "gains.json".')
    path = Path(raw)
    if not path.is_absolute() and base_dir is not None:
        path = base_dir / path
    try:
        g = load_gains_file(path)
    except MicrobeamError as exc:
        fail(f"gains.file = {raw!r}: {exc}")
    return dict(zip(GAIN_NAMES, (*g.abar, g.epsbar, g.omegabar), strict=True))

