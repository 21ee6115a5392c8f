"""The sweep spec model (:mod:`microbeam.sweep.spec`): constants, :class:`SweepSpec` and its canonical form.

:class:`SweepSpec` is a parsed, validated spec: its canonical JSON and hash,
its chunks and the inputs of any block of samples (grid or random design).
:func:`spec_from_canonical` rebuilds it from its canonical form. Parsing the
TOML lives in :mod:`microbeam.sweep.spec.parse`. The module is a little longer than the package's
~400-line rule: the dataclass, its canonical form and its inverse stay in one file, so a field (such
as the plant's kinetics) is added in one place.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Any

import numpy as np

from microbeam.control.gains import GAIN_NAMES as GAINS
from microbeam.errors import ConfigError, MicrobeamError
from microbeam.integrate.options import SolverOptions
from microbeam.integrate.rk_methods import RK_METHODS
from microbeam.model.params import PARAMETER_NAMES, Device
from microbeam.model.spec import Clamp, Kinetics, ModelSpec, Nonlinearity, Theory
from microbeam.sweep.spec.dimension import Dimension

__all__ = [
    "DEFAULT_SWEEP_METHOD",
    "DIMENSION_ORDER",
    "GAIN_NAMES",
    "INITIAL_NAMES",
    "SPEC_FORMAT",
    "SWEEP_DEVICES",
    "SWEEP_METHODS",
    "SweepSpec",
    "spec_from_canonical",
]

#: Engine methods of a sweep: the compiled adaptive ones and fixed-step RK4.
SWEEP_METHODS: tuple[str, ...] = (*RK_METHODS, "rk4-fixed")
#: The default engine method of a sweep: DOPRI5, not the package's DOP853 (``DEFAULT_METHOD``), because a
#: sweep's peak and settling-time summaries are taken at the accepted steps, and DOP853's six times
#: longer steps make them coarser (peak torque 2 %, settling time 3 % on the recorded sweeps).
DEFAULT_SWEEP_METHOD = "dopri5"
#: Devices a sweep can run on.
SWEEP_DEVICES: tuple[str, ...] = ("cpu", "gpu")
#: Version tag of the canonical spec (part of the hash).
SPEC_FORMAT = "microbeam-sweep-spec/1"

#: The plant choices of ``ModelSpec()`` left out of the canonical form (:meth:`SweepSpec.to_dict`).
_PLANT_DEFAULTS = {k: v for k, v in ModelSpec().to_dict().items()
                   if k in ("kinetics", "nonlinearity", "clamp")}
#: Normalised gains a sweep can vary (docs/gains.md).
GAIN_NAMES: tuple[str, ...] = GAINS
#: Initial-condition dimensions: first modal coordinate [m] and hub angle [rad].
INITIAL_NAMES: tuple[str, ...] = ("q_f0", "q_theta0")
#: Order of the dimensions (grid axes, random draws, store variables).
DIMENSION_ORDER: tuple[str, ...] = (
    *GAIN_NAMES,
    *(f"d_{p}" for p in PARAMETER_NAMES),
    *INITIAL_NAMES,
)


@dataclass(frozen=True)
class SweepSpec:
    """A parsed, validated sweep specification (see :mod:`microbeam.sweep.spec.reader`).

    Build it with :func:`~microbeam.sweep.spec.reader.load_spec`,
    :func:`~microbeam.sweep.spec.reader.spec_from_toml` or
    :func:`~microbeam.sweep.spec.reader.spec_from_dict`.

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
    theory : Theory
        Potential-energy formulation of plant and design model.
    nominal : Device
        Nominal device (SI); relative changes are taken from it.
    t_end : float or None
        Horizon [s] (the same for all samples), or None.
    periods : float or None
        Horizon in periods 2 pi / omega_1 of each sample's plant, or None.
    rtol, atol : float
        Tolerances (nondimensional state, docs/architecture.md "Units").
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
    method : str
        Engine method: a compiled adaptive method (``"dopri5"``, ``"dop853"``) or
        ``"rk4-fixed"`` (fixed RK4 steps, :func:`microbeam.integrate.fixed.integrate_fixed`).
    steps_per_period : float or None
        Steps per period of the fastest mode for ``"rk4-fixed"`` (None otherwise).
    kinetics : Kinetics
        Kinetic energy of the plant (``[plant] kinetics``; the design model keeps eq. 2).
    nonlinearity : Nonlinearity
        Geometric nonlinearity of the plant (``[plant] nonlinearity``; the design model keeps eq. 1).
    clamp : Clamp
        Clamp condition of the plant's basis (``[plant] clamp``).
    device : str
        ``"cpu"`` (lane-batched engine) or ``"gpu"`` (:func:`microbeam.integrate.gpu.integrate_gpu`);
        where it runs, not what: not part of the hash.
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
    theory: Theory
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
    method: str = DEFAULT_SWEEP_METHOD
    steps_per_period: float | None = None
    kinetics: Kinetics = Kinetics.PAPER
    nonlinearity: Nonlinearity = Nonlinearity.STRETCHING
    clamp: Clamp = Clamp.NATURAL
    device: str = field(default="cpu", compare=False)
    source: str = field(default="<dict>", compare=False)
    text: str = field(default="", compare=False, repr=False)

    # ---------------------------------------------------------------------------------------
    @property
    def plant_spec(self) -> ModelSpec:
        """The simulated plant's :class:`~microbeam.model.spec.ModelSpec` (the ``[plant]`` table)."""
        return ModelSpec(self.n_modes, self.theory, self.kinetics, self.nonlinearity, self.clamp)

    @property
    def design_spec(self) -> ModelSpec:
        """The design model's spec: one mode, the plant's theory, eqs. (1)-(2) (the controlled
        Lagrangian of eqs. 5-20 needs a constant mass matrix)."""
        return ModelSpec(1, self.theory)

    @property
    def solver_options(self) -> SolverOptions:
        """The spec's solver options (a compiled method; ``"rk4-fixed"`` uses only the bound)."""
        method = self.method if self.method in RK_METHODS else DEFAULT_SWEEP_METHOD
        return SolverOptions(method=method, rtol=self.rtol, atol=self.atol, max_steps=self.max_steps,
                             bound=self.bound)

    def with_device(self, device: str) -> SweepSpec:
        """The same sweep run on ``device`` (``"cpu"`` or ``"gpu"``; the hash is unchanged).

        Parameters
        ----------
        device : str
            Where to integrate.

        Returns
        -------
        SweepSpec
            The spec with that device.

        Raises
        ------
        ConfigError
            If the device is unknown, or ``"gpu"`` with the fixed-step method.
        """
        if device not in SWEEP_DEVICES:
            raise ConfigError(f"--device {device!r} is unknown; use one of {', '.join(SWEEP_DEVICES)}.")
        if device == "gpu" and self.method == "rk4-fixed":
            raise ConfigError('--device gpu runs the adaptive methods only; set solver.method = "dop853".')
        return replace(self, device=device)

    def to_dict(self) -> dict[str, Any]:
        """Canonical JSON-friendly form (SI values, defaults filled in); hashed by :attr:`hash`."""
        return {
            "format": SPEC_FORMAT,
            "design": self.design,
            "n_samples": self.n_samples,
            "seed": self.seed,
            "chunk_size": self.chunk_size,
            # the plant's choices beyond N and theory enter only when not the defaults, so the
            # hashes of specs written before they existed are unchanged
            "plant": {"n_modes": self.n_modes, "theory": str(self.theory),
                      **{k: str(v) for k, v in (("kinetics", self.kinetics),
                                                ("nonlinearity", self.nonlinearity), ("clamp", self.clamp))
                         if v != _PLANT_DEFAULTS[k]}},
            # an undamped nominal device (the default) hashes as before damping_ratio existed
            "nominal": {k: v for k, v in self.nominal.to_dict().items() if k != "damping_ratio" or v != 0.0},
            "horizon": {"t_end_s": self.t_end, "periods": self.periods},
            "solver": {
                "rtol": self.rtol,
                "atol": self.atol,
                "settling_band_rad": self.settling_band,
                "coarse_points": self.coarse_points,
                "max_steps": self.max_steps,
                "bound": self.bound,
                # engine options enter the canonical form only when not the defaults, so the
                # hashes of specs written before they existed are unchanged
                **({"method": self.method} if self.method != DEFAULT_SWEEP_METHOD else {}),
                **({"steps_per_period": self.steps_per_period} if self.steps_per_period is not None else {}),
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
            theory=Theory.parse(data["plant"]["theory"]),
            kinetics=Kinetics.parse(data["plant"].get("kinetics", "paper")),
            nonlinearity=Nonlinearity.parse(data["plant"].get("nonlinearity", "stretching")),
            clamp=Clamp.parse(data["plant"].get("clamp", "natural")),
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
            method=so.get("method", DEFAULT_SWEEP_METHOD),
            steps_per_period=so.get("steps_per_period"),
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
