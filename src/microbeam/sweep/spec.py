"""Sweep specifications: a TOML file describing many closed-loop trajectories.

A sweep varies some of the controller gains, some device parameters (as
relative changes of the nominal device) and the initial condition over a
**grid** (Cartesian product) or over **random** samples drawn with a seed, and
integrates every sample over one horizon. The file (all sections optional
except ``[horizon]``)::

    [sweep]
    design = "grid"            # "grid" or "random"
    # samples = 10000          # random only: number of samples
    # seed = 1                 # random only: seed of the PCG64 stream
    chunk_size = 1000          # samples per committed chunk of the store

    [plant]
    n_modes = 1                # modes N of the simulated plant
    theory = "paper"           # potential-energy formulation (plant and design model)

    [nominal]                  # nominal device, keys and units of a scenario's [device]
    length = "500 um"          # (left out: Table 1)

    [horizon]                  # exactly one of:
    t_end = "0.6 ms"           # horizon [s], the same for every sample
    # periods = 8.0            # horizon in periods 2 pi / omega_1 of each sample's plant

    [solver]
    rtol = 1e-8                # tolerances of the nondimensional state (DESIGN.md)
    atol = 1e-10
    settling_band = "1e-4 rad" # band on |q_theta - theta_d| for the settling time
    coarse_points = 0          # k >= 2: also store k equally spaced states in [0, t_end]
    max_steps = 1000000        # step budget per trajectory
    bound = 1e6                # divergence bound on max |y_i| (nondimensional state)

    [gains]                    # normalised gains (DESIGN.md); default DEFAULT_GAINS
    abar1 = 1.0
    abar2 = { values = [1.5, 1.9136, 2.2] }
    epsbar = { min = 0.5, max = 2.0, num = 4 }
    omegabar = { min = 0.05, max = 0.5, num = 4, scale = "log" }

    [device]                   # relative changes p = p0 (1 + delta) of the nominal
    target = "plant"           # default target: "plant" (plant only) or "both" (plant and design model)
    length = { min = -0.1, max = 0.1, num = 5 }
    youngs_modulus = { value = 0.02, target = "both" }

    [initial]
    q_f0 = "1e-7 m"            # first modal coordinate [m] (the paper's initial condition)
    q_theta0 = "0 rad"         # hub angle [rad]; all velocities start at zero

Every varied quantity is a **dimension**. A dimension is a fixed value (a
number, or a quantity string with units for ``q_f0``, ``q_theta0``), or a
table with exactly one of ``value = x``, ``values = [...]`` or
``min``/``max`` (plus ``num`` in grid mode and optional ``scale = "log"``).
In grid mode a range gives ``num`` points (``linspace`` or ``geomspace``); in
random mode a range is sampled uniformly (log-uniformly for ``scale = "log"``)
and a ``values`` list uniformly among its entries. Grid samples are ordered
like ``numpy.unravel_index`` (C order) over the dimensions in the order of
:data:`DIMENSION_ORDER`, so the initial condition varies fastest.

Random samples use one PCG64 stream: sample ``i`` uses the draws
``i * d ... (i + 1) * d - 1`` (``d`` varied dimensions), so any block of
samples can be regenerated on its own (:meth:`SweepSpec.inputs`).

The parsed spec is canonicalised (units converted to SI, defaults filled in)
and its SHA-256 over canonical JSON (:attr:`SweepSpec.hash`) identifies it: two
files that say the same thing in different words have the same hash. Unknown
sections or keys and invalid values raise :class:`~microbeam.errors.ConfigError`
naming the key, the value, the rule and the fix.
"""

from __future__ import annotations

import hashlib
import json
import math
import tomllib
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from microbeam.control.gains import DEFAULT_GAINS
from microbeam.errors import ConfigError, MicrobeamError
from microbeam.params import PARAMETER_NAMES, TABLE1, Device
from microbeam.theories import THEORIES

__all__ = [
    "DIMENSION_ORDER",
    "GAIN_NAMES",
    "INITIAL_NAMES",
    "SPEC_FORMAT",
    "Dimension",
    "SweepSpec",
    "load_spec",
    "spec_from_canonical",
    "spec_from_dict",
    "spec_from_toml",
]

#: Version tag of the canonical spec (part of the hash).
SPEC_FORMAT = "microbeam-sweep-spec/1"
#: Normalised gains a sweep can vary (DESIGN.md, "Controller gains").
GAIN_NAMES: tuple[str, ...] = ("abar1", "abar2", "abar3", "epsbar", "omegabar")
#: Initial-condition dimensions: first modal coordinate [m] and hub angle [rad].
INITIAL_NAMES: tuple[str, ...] = ("q_f0", "q_theta0")
#: Order of the dimensions (grid axes, random draws, store variables).
DIMENSION_ORDER: tuple[str, ...] = (
    *GAIN_NAMES,
    *(f"d_{p}" for p in PARAMETER_NAMES),
    *INITIAL_NAMES,
)

_MAX_SAMPLES = 10**10
_MAX_CHUNK = 10**6
_MAX_COARSE = 100_000
_MAX_MODES = 20
_SECTIONS = ("sweep", "plant", "nominal", "horizon", "solver", "gains", "device", "initial")
_SECTION_KEYS: dict[str, tuple[str, ...]] = {
    "sweep": ("design", "samples", "seed", "chunk_size"),
    "plant": ("n_modes", "theory"),
    "horizon": ("t_end", "periods"),
    "solver": ("rtol", "atol", "settling_band", "coarse_points", "max_steps", "bound"),
    "gains": GAIN_NAMES,
    "device": ("target", *PARAMETER_NAMES),
    "initial": INITIAL_NAMES,
}
_DEFAULT_GAINS = dict(
    zip(GAIN_NAMES, (*DEFAULT_GAINS.abar, DEFAULT_GAINS.epsbar, DEFAULT_GAINS.omegabar), strict=True)
)
_INITIAL_UNITS = {"q_f0": "m", "q_theta0": "rad"}
_DEFAULT_INITIAL = {"q_f0": 1e-7, "q_theta0": 0.0}
_TARGETS = ("plant", "both")


class _SpecError(ConfigError):
    """Internal: a ConfigError raised while parsing (re-raised with the source prefixed)."""


def _fail(msg: str) -> None:
    raise _SpecError(msg)


def _is_number(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool)


def _quantity(key: str, raw: Any, unit: str | None) -> float:
    """A finite float from a number, or (when ``unit``) a quantity string such as '1e-7 m'."""
    if _is_number(raw):
        value = float(raw)
    elif isinstance(raw, str) and unit is not None:
        from microbeam.config import parse_quantity

        try:
            value = parse_quantity(raw, unit, key=key)
        except MicrobeamError as exc:
            raise _SpecError(str(exc)) from None
    else:
        what = f"a number or a quantity string such as '1 {unit}'" if unit else "a number"
        _fail(f"{key} = {raw!r} is a {type(raw).__name__}; give {what}.")
    if not math.isfinite(value):
        _fail(f"{key} = {raw!r} is not finite; give a finite value.")
    return value


def _integer(key: str, raw: Any, lo: int, hi: int, hint: str) -> int:
    if isinstance(raw, bool) or not isinstance(raw, int):
        _fail(f"{key} = {raw!r} must be an integer in [{lo}, {hi}]; {hint}.")
    if not lo <= raw <= hi:
        _fail(f"{key} = {raw!r} is outside [{lo}, {hi}]; {hint}.")
    return int(raw)


def _check_table(key: str, table: Any, allowed: tuple[str, ...]) -> dict[str, Any]:
    if not isinstance(table, dict):
        _fail(f"[{key}] must be a table, got {table!r}; write it as a [{key}] section.")
    unknown = [k for k in table if k not in allowed]
    if unknown:
        _fail(
            f"unknown key {key}.{unknown[0]} = {table[unknown[0]]!r}; valid keys of [{key}] are "
            f"{', '.join(allowed)}."
        )
    return table


@dataclass(frozen=True)
class Dimension:
    """One swept (or fixed) quantity of a sweep.

    Attributes
    ----------
    name : str
        Store variable name: a gain (``"abar2"``), a relative device change
        (``"d_length"``) or an initial condition (``"q_f0"``).
    kind : str
        ``"fixed"`` (one value), ``"values"`` (a list) or ``"range"`` (``min``, ``max``).
    values : tuple of float
        The value (fixed), the list (values) or ``(min, max)`` (range), SI units.
    num : int or None
        Points of a range in grid mode (None in random mode).
    scale : str
        ``"linear"`` or ``"log"`` spacing / sampling of a range.
    target : str or None
        For device changes: ``"plant"`` or ``"both"`` (plant and design model).
    unit : str
        Unit of the values (``"1"`` for dimensionless).
    """

    name: str
    kind: str
    values: tuple[float, ...]
    num: int | None = None
    scale: str = "linear"
    target: str | None = None
    unit: str = "1"

    @property
    def parameter(self) -> str:
        """The device parameter name of a ``d_<name>`` dimension (else the name itself)."""
        return self.name[2:] if self.name.startswith("d_") else self.name

    def grid_values(self) -> np.ndarray:
        """The values this dimension takes in grid mode."""
        if self.kind == "range":
            lo, hi = self.values
            if self.scale == "log":
                return np.geomspace(lo, hi, self.num)
            return np.linspace(lo, hi, self.num)
        return np.array(self.values, dtype=float)

    @property
    def varied(self) -> bool:
        """Whether the dimension takes more than one value (grid) or is sampled (random)."""
        return self.kind == "range" or len(self.values) > 1

    def from_uniform(self, u: np.ndarray) -> np.ndarray:
        """Map uniform draws to samples of this dimension (random mode).

        Parameters
        ----------
        u : numpy.ndarray
            Uniform draws in [0, 1).

        Returns
        -------
        numpy.ndarray
            Samples (SI units): uniform or log-uniform in a range, uniform among ``values``.
        """
        if self.kind == "range":
            lo, hi = self.values
            if self.scale == "log":
                return np.exp(math.log(lo) + u * (math.log(hi) - math.log(lo)))
            return lo + u * (hi - lo)
        vals = np.array(self.values, dtype=float)
        idx = np.minimum((u * vals.size).astype(np.int64), vals.size - 1)
        return vals[idx]

    def to_dict(self) -> dict[str, Any]:
        """Canonical JSON-friendly form (part of the spec hash)."""
        out: dict[str, Any] = {"kind": self.kind, "values": list(self.values), "unit": self.unit}
        if self.kind == "range":
            out["scale"] = self.scale
            if self.num is not None:
                out["num"] = self.num
        if self.target is not None:
            out["target"] = self.target
        return out


def _dimension(
    key: str,
    raw: Any,
    *,
    unit: str | None,
    design: str,
    device: bool,
    default_target: str,
    check,
) -> Dimension:
    """Parse one dimension (fixed value or table), validating every value with ``check``."""
    name = key.split(".")[-1]
    store_name = f"d_{name}" if device else name
    store_unit = unit or "1"
    target = default_target if device else None
    if not isinstance(raw, dict):
        v = _quantity(key, raw, unit)
        check(key, v)
        return Dimension(store_name, "fixed", (v,), target=target, unit=store_unit)
    allowed = ("value", "values", "min", "max", "num", "scale") + (("target",) if device else ())
    _check_table(key, raw, allowed)
    if device and "target" in raw:
        target = raw["target"]
        if target not in _TARGETS:
            _fail(
                f'{key}.target = {target!r} is not a valid target; use "plant" (change the '
                f'simulated plant only) or "both" (plant and design model).'
            )
    forms = [f for f in ("value", "values", "min") if f in raw]
    if "max" in raw and "min" not in raw:
        forms.append("max")
    if len(forms) != 1:
        _fail(
            f"{key} = {raw!r} must have exactly one of 'value', 'values' or 'min'/'max'; "
            f"found {forms or 'none'}."
        )
    form = forms[0]
    extra = [k for k in ("num", "scale") if k in raw]
    if form in ("value", "values") and extra:
        _fail(f"{key}.{extra[0]} = {raw[extra[0]]!r} only applies to a 'min'/'max' range; remove it.")
    if form == "value":
        v = _quantity(f"{key}.value", raw["value"], unit)
        check(f"{key}.value", v)
        return Dimension(store_name, "fixed", (v,), target=target, unit=store_unit)
    if form == "values":
        vals = raw["values"]
        if not isinstance(vals, list) or not vals:
            _fail(f"{key}.values = {vals!r} must be a non-empty list of values, e.g. [1.0, 2.0].")
        parsed = []
        for i, item in enumerate(vals):
            v = _quantity(f"{key}.values[{i}]", item, unit)
            check(f"{key}.values[{i}]", v)
            parsed.append(v)
        if len(parsed) == 1:
            return Dimension(store_name, "fixed", (parsed[0],), target=target, unit=store_unit)
        return Dimension(store_name, "values", tuple(parsed), target=target, unit=store_unit)
    if "max" not in raw or "min" not in raw:
        _fail(f"{key} = {raw!r} gives a range without {'max' if 'min' in raw else 'min'}; give both.")
    lo = _quantity(f"{key}.min", raw["min"], unit)
    hi = _quantity(f"{key}.max", raw["max"], unit)
    check(f"{key}.min", lo)
    check(f"{key}.max", hi)
    if not lo < hi:
        _fail(
            f"{key}.min = {lo!r} must be < {key}.max = {hi!r}; for one value write "
            f"{name} = {lo!r} instead of a range."
        )
    scale = raw.get("scale", "linear")
    if scale not in ("linear", "log"):
        _fail(f'{key}.scale = {scale!r} is not a valid scale; use "linear" or "log".')
    if scale == "log" and lo <= 0:
        _fail(f'{key}.min = {lo!r} must be > 0 for scale = "log"; use a positive min or scale = "linear".')
    num = raw.get("num")
    if design == "grid":
        if num is None:
            _fail(f"{key} = {raw!r} is a range in a grid sweep but has no 'num'; add num = <points >= 2>.")
        num = _integer(f"{key}.num", num, 2, 10**7, "give the number of grid points (>= 2)")
    elif num is not None:
        _fail(
            f"{key}.num = {num!r} is not used by a random sweep (ranges are sampled uniformly); "
            f'remove it, or set sweep.design = "grid".'
        )
    return Dimension(store_name, "range", (lo, hi), num=num, scale=scale, target=target, unit=store_unit)


def _gain_check(name: str):
    def check(key: str, v: float) -> None:
        if name == "omegabar" and v < 0:
            _fail(
                f"{key} = {v!r} must be >= 0: eq. (14) needs omega >= 0 (0 switches damping "
                f"injection off); give a non-negative omegabar."
            )

    return check


def _delta_check(key: str, v: float) -> None:
    if v <= -1.0:
        _fail(
            f"{key} = {v!r} is a relative change p = p0 (1 + delta) and must be > -1 so the "
            f"parameter stays positive; give a value > -1 (e.g. -0.1 for 10 % less)."
        )


def _no_check(key: str, v: float) -> None:
    return None


@dataclass(frozen=True)
class SweepSpec:
    """A parsed, validated sweep specification (see the module docstring).

    Build it with :func:`load_spec`, :func:`spec_from_toml` or :func:`spec_from_dict`.

    Attributes
    ----------
    design : str
        ``"grid"`` or ``"random"``.
    n_samples : int
        Number of samples.
    seed : int or None
        Seed of the random stream (random design).
    chunk_size : int
        Samples per committed chunk.
    n_modes : int
        Modes N of the plant (the controller is designed on one mode).
    theory : str
        Potential-energy formulation of plant and design model.
    nominal : Device
        Nominal device (SI); relative changes are taken from it.
    t_end : float or None
        Horizon [s] (the same for all samples), or None.
    periods : float or None
        Horizon in periods 2 pi / omega_1 of each sample's plant, or None.
    rtol, atol : float
        Tolerances (nondimensional state, DESIGN.md).
    settling_band : float
        Band [rad] on ``|q_theta - theta_d|`` for the settling time.
    coarse_points : int
        Number of stored coarse states per trajectory (0: none).
    max_steps : int
        Step budget per trajectory.
    bound : float
        Divergence bound on the nondimensional state.
    dimensions : tuple of Dimension
        Every gain, the given device changes and the initial condition, in
        :data:`DIMENSION_ORDER`.
    source : str
        Where the spec came from (not part of the hash).
    text : str
        The TOML text it was parsed from, if any (not part of the hash).
    """

    design: str
    n_samples: int
    seed: int | None
    chunk_size: int
    n_modes: int
    theory: str
    nominal: Device
    t_end: float | None
    periods: float | None
    rtol: float
    atol: float
    settling_band: float
    coarse_points: int
    max_steps: int
    bound: float
    dimensions: tuple[Dimension, ...]
    source: str = field(default="<dict>", compare=False)
    text: str = field(default="", compare=False, repr=False)

    # ---------------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Canonical JSON-friendly form (SI values, defaults filled in); hashed by :attr:`hash`."""
        return {
            "format": SPEC_FORMAT,
            "design": self.design,
            "n_samples": self.n_samples,
            "seed": self.seed,
            "chunk_size": self.chunk_size,
            "plant": {"n_modes": self.n_modes, "theory": self.theory},
            "nominal": self.nominal.to_dict(),
            "horizon": {"t_end_s": self.t_end, "periods": self.periods},
            "solver": {
                "rtol": self.rtol,
                "atol": self.atol,
                "settling_band_rad": self.settling_band,
                "coarse_points": self.coarse_points,
                "max_steps": self.max_steps,
                "bound": self.bound,
            },
            "dimensions": {d.name: d.to_dict() for d in self.dimensions},
        }

    def canonical_json(self) -> str:
        """The canonical JSON text of :meth:`to_dict` (sorted keys, no whitespace)."""
        return json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"), allow_nan=False)

    @cached_property
    def hash(self) -> str:
        """SHA-256 (hex) of :meth:`canonical_json`: identifies the sweep."""
        return hashlib.sha256(self.canonical_json().encode()).hexdigest()

    # ---------------------------------------------------------------------------------------
    @property
    def n_chunks(self) -> int:
        """Number of chunks ``ceil(n_samples / chunk_size)``."""
        return -(-self.n_samples // self.chunk_size)

    def chunk_bounds(self, chunk: int) -> tuple[int, int]:
        """Sample range of a chunk.

        Parameters
        ----------
        chunk : int
            Chunk index, ``0 <= chunk < n_chunks``.

        Returns
        -------
        tuple of int
            ``(start, stop)``: the chunk holds samples ``start .. stop - 1``.

        Raises
        ------
        ConfigError
            If ``chunk`` is not a chunk of this sweep.
        """
        if (
            isinstance(chunk, bool)
            or not isinstance(chunk, int | np.integer)
            or not 0 <= chunk < self.n_chunks
        ):
            raise ConfigError(
                f"chunk = {chunk!r} is not a chunk of this sweep; valid chunks are 0 .. {self.n_chunks - 1}."
            )
        start = int(chunk) * self.chunk_size
        return start, min(start + self.chunk_size, self.n_samples)

    def dimension(self, name: str) -> Dimension:
        """The dimension called ``name``.

        Parameters
        ----------
        name : str
            A gain, ``d_<parameter>`` or an initial condition.

        Returns
        -------
        Dimension
            The dimension.

        Raises
        ------
        KeyError
            If the spec has no such dimension.
        """
        for d in self.dimensions:
            if d.name == name:
                return d
        raise KeyError(name)

    @property
    def device_dimensions(self) -> tuple[Dimension, ...]:
        """The relative device changes ``d_<parameter>`` given in the spec."""
        return tuple(d for d in self.dimensions if d.name.startswith("d_"))

    @property
    def varied(self) -> tuple[Dimension, ...]:
        """The dimensions that take more than one value."""
        return tuple(d for d in self.dimensions if d.varied)

    @property
    def grid_shape(self) -> tuple[int, ...]:
        """Number of grid values of each dimension (grid design)."""
        return tuple(d.grid_values().size for d in self.dimensions)

    def inputs(self, start: int = 0, stop: int | None = None) -> dict[str, np.ndarray]:
        """Input values of samples ``start .. stop - 1`` (every dimension, SI units).

        Parameters
        ----------
        start, stop : int
            Sample range (default: all samples).

        Returns
        -------
        dict of str to numpy.ndarray
            One ``(stop - start,)`` float64 array per dimension.
        """
        stop = self.n_samples if stop is None else stop
        if not 0 <= start <= stop <= self.n_samples:
            raise ConfigError(
                f"sample range [{start}, {stop}) is outside [0, {self.n_samples}); pass 0 <= start <= "
                f"stop <= n_samples."
            )
        count = stop - start
        out: dict[str, np.ndarray] = {}
        if self.design == "grid":
            idx = np.unravel_index(np.arange(start, stop, dtype=np.int64), self.grid_shape)
            for d, k in zip(self.dimensions, idx, strict=True):
                out[d.name] = d.grid_values()[k]
            return out
        varied = self.varied
        u = np.empty((count, 0))
        if varied:
            gen = np.random.Generator(np.random.PCG64(self.seed))
            gen.bit_generator.advance(start * len(varied))
            u = gen.random((count, len(varied)))
        j = 0
        for d in self.dimensions:
            if d.varied:
                out[d.name] = d.from_uniform(u[:, j])
                j += 1
            else:
                out[d.name] = np.full(count, d.values[0])
        return out


# ------------------------------------------------------------------------------------------
# parsing
# ------------------------------------------------------------------------------------------


def load_spec(path: str | Path) -> SweepSpec:
    """Read and validate a sweep spec file (see the module docstring).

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
    from microbeam.config import read_text_file

    text = read_text_file(path, "Sweep spec", "check the SPEC path")
    return spec_from_toml(text, source=str(path))


def spec_from_toml(text: str, *, source: str = "<string>") -> SweepSpec:
    """Parse a sweep spec from TOML text (see :func:`load_spec`).

    Parameters
    ----------
    text : str
        The TOML text.
    source : str, optional
        Name used in error messages.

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
    return spec_from_dict(data, source=source, text=text)


def spec_from_dict(data: dict[str, Any], *, source: str = "<dict>", text: str = "") -> SweepSpec:
    """Build a :class:`SweepSpec` from parsed TOML tables.

    Parameters
    ----------
    data : dict
        The tables (as from :func:`tomllib.loads`).
    source : str, optional
        Name used in error messages.
    text : str, optional
        Original text, stored beside the spec.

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
        return _parse(data, source, text)
    except _SpecError as exc:
        raise ConfigError(f"{source}: {exc}") from None


def _parse(data: dict[str, Any], source: str, text: str) -> SweepSpec:
    if not isinstance(data, dict):
        _fail(f"the spec must be a table of sections, got {type(data).__name__}.")
    unknown = [k for k in data if k not in _SECTIONS]
    if unknown:
        _fail(f"unknown section [{unknown[0]}]; valid sections are {', '.join(f'[{s}]' for s in _SECTIONS)}.")
    tables = {s: _check_table(s, data.get(s, {}), keys) for s, keys in _SECTION_KEYS.items()}

    sw = tables["sweep"]
    design = sw.get("design", "grid")
    if design not in ("grid", "random"):
        _fail(f'sweep.design = {design!r} is not a valid design; use "grid" or "random".')
    if design == "grid":
        for k in ("samples", "seed"):
            if k in sw:
                _fail(
                    f'sweep.{k} = {sw[k]!r} only applies to sweep.design = "random"; remove it '
                    f"(a grid has the product of the dimension sizes as its samples)."
                )
        seed = None
    else:
        if "samples" not in sw:
            _fail("sweep.samples is missing; a random sweep needs samples = <number of samples >= 1>.")
        if "seed" not in sw:
            _fail("sweep.seed is missing; a random sweep needs seed = <integer >= 0> to be reproducible.")
        seed = _integer("sweep.seed", sw["seed"], 0, 2**63 - 1, "give a non-negative integer seed")
    chunk_size = _integer(
        "sweep.chunk_size",
        sw.get("chunk_size", 1000),
        1,
        _MAX_CHUNK,
        "give the samples per committed chunk, e.g. 1000",
    )

    pl = tables["plant"]
    n_modes = _integer(
        "plant.n_modes",
        pl.get("n_modes", 1),
        1,
        _MAX_MODES,
        "give the number of plant modes N (the controller uses mode 1)",
    )
    theory = pl.get("theory", "paper")
    if theory not in THEORIES:
        _fail(f"plant.theory = {theory!r} is unknown; valid theories are {', '.join(THEORIES)}.")

    nominal = _nominal(data.get("nominal", {}))

    hz = tables["horizon"]
    given = [k for k in ("t_end", "periods") if k in hz]
    if len(given) != 1:
        _fail(
            f'[horizon] must give exactly one of t_end (seconds, e.g. t_end = "0.6 ms") or periods '
            f"(periods 2 pi / omega_1 of the plant); found {given or 'none'}."
        )
    t_end = periods = None
    if "t_end" in hz:
        t_end = _quantity("horizon.t_end", hz["t_end"], "s")
        if t_end <= 0:
            _fail(f'horizon.t_end = {hz["t_end"]!r} must be > 0; give a positive horizon such as "0.6 ms".')
    else:
        periods = _quantity("horizon.periods", hz["periods"], None)
        if periods <= 0:
            _fail(f"horizon.periods = {periods!r} must be > 0; give a positive number of periods.")

    so = tables["solver"]
    rtol = _quantity("solver.rtol", so.get("rtol", 1e-8), None)
    if not 1e-14 <= rtol <= 1e-1:
        _fail(f"solver.rtol = {rtol!r} is outside [1e-14, 1e-1]; give a relative tolerance in that range.")
    atol = _quantity("solver.atol", so.get("atol", 1e-10), None)
    if atol <= 0:
        _fail(f"solver.atol = {atol!r} must be > 0 (nondimensional state units); give e.g. 1e-10.")
    band = _quantity("solver.settling_band", so.get("settling_band", 1e-4), "rad")
    if band <= 0:
        _fail(
            f'solver.settling_band = {so.get("settling_band")!r} must be > 0; give a band such as "1e-4 rad".'
        )
    coarse = so.get("coarse_points", 0)
    coarse = _integer(
        "solver.coarse_points",
        coarse,
        0,
        _MAX_COARSE,
        "give 0 (no coarse trajectories) or the number of stored states k >= 2",
    )
    if coarse == 1:
        _fail("solver.coarse_points = 1 is not allowed; give 0 (none) or k >= 2 (k points from 0 to t_end).")
    max_steps = _integer(
        "solver.max_steps",
        so.get("max_steps", 1_000_000),
        1,
        10**9,
        "give the step budget per trajectory, e.g. 1000000",
    )
    bound = _quantity("solver.bound", so.get("bound", 1e6), None)
    if bound <= 0:
        _fail(f"solver.bound = {bound!r} must be > 0 (cap on max |y_i|, nondimensional); give e.g. 1e6.")

    dims: list[Dimension] = []
    gn = tables["gains"]
    for name in GAIN_NAMES:
        dims.append(
            _dimension(
                f"gains.{name}",
                gn.get(name, _DEFAULT_GAINS[name]),
                unit=None,
                design=design,
                device=False,
                default_target="plant",
                check=_gain_check(name),
            )
        )
    dv = tables["device"]
    default_target = dv.get("target", "plant")
    if default_target not in _TARGETS:
        _fail(
            f'device.target = {default_target!r} is not a valid target; use "plant" (change the simulated '
            f'plant only) or "both" (plant and design model).'
        )
    for name in PARAMETER_NAMES:
        if name not in dv:
            continue
        if getattr(nominal, name) == 0.0:
            _fail(
                f"device.{name}: the nominal {name} is 0, so a relative change p0 (1 + delta) does "
                f"nothing; give a nonzero nominal value in [nominal] or remove device.{name}."
            )
        dims.append(
            _dimension(
                f"device.{name}",
                dv[name],
                unit=None,
                design=design,
                device=True,
                default_target=default_target,
                check=_delta_check,
            )
        )
    ini = tables["initial"]
    for name in INITIAL_NAMES:
        dims.append(
            _dimension(
                f"initial.{name}",
                ini.get(name, _DEFAULT_INITIAL[name]),
                unit=_INITIAL_UNITS[name],
                design=design,
                device=False,
                default_target="plant",
                check=_no_check,
            )
        )

    if design == "grid":
        n_samples = math.prod(d.grid_values().size for d in dims)
        if n_samples > _MAX_SAMPLES:
            _fail(
                f"the grid has {n_samples} samples, more than {_MAX_SAMPLES}; use fewer points "
                f"or a random sweep."
            )
    else:
        n_samples = _integer(
            "sweep.samples", sw["samples"], 1, _MAX_SAMPLES, "give the number of random samples"
        )

    return SweepSpec(
        design=design,
        n_samples=n_samples,
        seed=seed,
        chunk_size=chunk_size,
        n_modes=n_modes,
        theory=theory,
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
        source=source,
        text=text,
    )


def _nominal(table: Any) -> Device:
    if not isinstance(table, dict):
        _fail(f"[nominal] must be a table, got {table!r}; write it as a [nominal] section.")
    if not table:
        return TABLE1
    from microbeam.config import scenario_from_dict

    try:
        return scenario_from_dict({"device": table}, source="nominal").device
    except MicrobeamError as exc:
        msg = str(exc).replace("nominal: ", "", 1).replace("device.", "nominal.")
        raise _SpecError(msg) from None


def spec_from_canonical(data: dict[str, Any], *, source: str = "<store>", text: str = "") -> SweepSpec:
    """Rebuild a :class:`SweepSpec` from its canonical form (:meth:`SweepSpec.to_dict`).

    Parameters
    ----------
    data : dict
        The canonical dict, e.g. ``json.loads(store.attrs["spec_json"])``.
    source : str, optional
        Name used in messages.
    text : str, optional
        The original TOML text, if known.

    Returns
    -------
    SweepSpec
        A spec with the same :attr:`SweepSpec.hash`.

    Raises
    ------
    ConfigError
        If ``data`` is not a canonical spec of this format.
    """
    try:
        if data.get("format") != SPEC_FORMAT:
            raise KeyError("format")
        dims = tuple(
            Dimension(
                name=name,
                kind=d["kind"],
                values=tuple(float(v) for v in d["values"]),
                num=d.get("num"),
                scale=d.get("scale", "linear"),
                target=d.get("target"),
                unit=d["unit"],
            )
            for name, d in data["dimensions"].items()
        )
        so, hz = data["solver"], data["horizon"]
        spec = SweepSpec(
            design=data["design"],
            n_samples=int(data["n_samples"]),
            seed=data["seed"],
            chunk_size=int(data["chunk_size"]),
            n_modes=int(data["plant"]["n_modes"]),
            theory=data["plant"]["theory"],
            nominal=Device(**data["nominal"]),
            t_end=hz["t_end_s"],
            periods=hz["periods"],
            rtol=so["rtol"],
            atol=so["atol"],
            settling_band=so["settling_band_rad"],
            coarse_points=int(so["coarse_points"]),
            max_steps=int(so["max_steps"]),
            bound=so["bound"],
            dimensions=dims,
            source=source,
            text=text,
        )
    except (KeyError, TypeError, ValueError, AttributeError, MicrobeamError) as exc:
        raise ConfigError(
            f"{source}: the stored spec is not a canonical {SPEC_FORMAT} spec ({exc!r}); the store was "
            f"written by another version of microbeam, so rerun the sweep into a new store."
        ) from None
    order = {name: i for i, name in enumerate(DIMENSION_ORDER)}
    if [order.get(d.name, -1) for d in dims] != sorted(order.get(d.name, -1) for d in dims):
        spec = replace(spec, dimensions=tuple(sorted(dims, key=lambda d: order.get(d.name, -1))))
    return spec
