"""Sweep specifications: a TOML file describing many closed-loop trajectories.

A sweep spec is **a scenario plus its dimensions**. A sweep varies some of the controller gains,
some device parameters (as relative changes of the nominal device) and the initial condition over
a **grid** (Cartesian product) or over **random** samples drawn with a seed, and integrates every
sample over one horizon. The scenario's sections (``[device]``, ``[model]``: the file of every
command's ``--config``) are read by the scenario reader itself
(:mod:`microbeam.sweep.spec.base`, :func:`microbeam.model.scenario.scenario_from_dict`). The file
(all sections optional except ``[horizon]``)::

    [sweep]
    design = "grid"            # "grid" or "random"
    # samples = 10000          # random only: number of samples
    # seed = 1                 # random only: seed of the PCG64 stream
    chunk_size = 1000          # samples per committed chunk of the store
    # scenario = "device.toml" # a scenario file as the base (relative to the spec); the spec's
                               # [model] keys and nominal [device] values override it key by key

    [model]                    # the scenario's [model] keys: the simulated plant
    modes = 1                  # modes N of the plant (at most 20)
    theory = "paper"           # potential-energy formulation (plant and design model)
    kinetics = "paper"         # paper (eq. 2), conventional, full (the plant)

    [horizon]                  # exactly one of:
    t_end = "0.6 ms"           # horizon [s], the same for every sample
    # periods = 8.0            # horizon in periods 2 pi / omega_1 of each sample's plant

    [solver]
    rtol = 1e-8                # tolerances of the nondimensional state (docs/architecture.md)
    atol = 1e-10
    settling_band = "1e-4 rad" # band on |q_theta - theta_d| for the settling time
    coarse_points = 0          # k >= 2: also store k equally spaced states in [0, t_end]
    max_steps = 1000000        # step budget per trajectory
    bound = 1e3                # divergence bound on max |y_i| (nondimensional state)

    [gains]                    # normalised gains (docs/gains.md); default DEFAULT_GAINS
    # file = "g.json"          # or those of a gains file (tune --gains-out), relative to the spec;
                               # the keys below override its values
    abar1 = 1.0
    abar2 = { values = [1.5, 1.9136, 2.2] }
    epsbar = { min = 0.5, max = 2.0, num = 4 }
    omegabar = { min = 0.05, max = 0.5, num = 4, scale = "log" }

    [device]                   # the nominal device, and relative changes p = p0 (1 + delta) of it
    width = "30 um"            # a quantity string (or quality_factor): the nominal value, the
                               # scenario's keys and units (left out: the scenario's, else Table 1)
    target = "plant"           # default target: "plant" (plant only) or "both" (plant and design model)
    length = { min = -0.1, max = 0.1, num = 5 }           # a table or a plain number: a change
    youngs_modulus = { value = 0.02, target = "both" }

    [initial]
    q_f0 = "1e-7 m"            # first modal coordinate [m] (the paper's initial condition)
    q_theta0 = "0 rad"         # hub angle [rad]; all velocities start at zero

Older spellings, read with the same meaning and the same hash: ``[plant]`` for ``[model]`` (its
``n_modes`` for ``modes``, with a DeprecationWarning) and ``[nominal]`` for the nominal values of
``[device]`` (a scenario's ``[device]`` keys; plain numbers are SI there). ``[model]`` beside
``[plant]``, or one key both in ``[nominal]`` and as a nominal value of ``[device]``, is an error.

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

This module is the public face of the sweep spec; the code lives in
:mod:`~microbeam.sweep.spec.schema` (:class:`SweepSpec`, the constants and the
canonical form), :mod:`~microbeam.sweep.spec.parse` (reading and validating a
file), :mod:`~microbeam.sweep.spec.base` (the scenario part: plant model and nominal device),
:mod:`~microbeam.sweep.spec.dimension` (one dimension) and
:mod:`~microbeam.sweep.spec.values` (checks of single values).
"""

from __future__ import annotations

from microbeam.sweep.spec.dimension import Dimension
from microbeam.sweep.spec.parse import load_spec, spec_from_dict, spec_from_toml
from microbeam.sweep.spec.schema import (
    DIMENSION_ORDER,
    GAIN_NAMES,
    INITIAL_NAMES,
    SPEC_FORMAT,
    SweepSpec,
    spec_from_canonical,
)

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
