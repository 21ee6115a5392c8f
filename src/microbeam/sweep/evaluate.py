"""Evaluate a block of sweep samples with the lane-batched engine, through the one physics path.

For a block of samples this module

1. deduplicates the parameter rows (gains and device changes), so a block in which only
   the initial condition varies assembles one closed loop and shares it between all lanes
   (a zero-stride view, no copies);
2. builds, for the ``U`` unique rows at once, the design models and the gains
   (:meth:`microbeam.model.assembly.HubBeamModel.from_device` and :meth:`microbeam.control.Gains.to_si`
   on a batch), checks eqs. (22)–(26) (:func:`microbeam.control.check_gains`), and for the
   rows whose gains are valid designs the controlled Lagrangian
   (:func:`microbeam.control.design_controlled_lagrangian`), derives the perturbed plants
   (:meth:`microbeam.model.plant.Plant.with_changes`) and writes the closed loops in the engine's
   variables (:func:`microbeam.closed_loop.nondim_system`) -- the same functions a single
   run calls, on arrays;
3. integrates the valid samples with the spec's engine -- :func:`microbeam.integrate.integrate_batch`
   (``solver.method`` ``"dopri5"`` or ``"dop853"``), :func:`microbeam.integrate.fixed.integrate_fixed`
   (``"rk4-fixed"``) or, with ``solver.device = "gpu"`` (``--device gpu``),
   :func:`microbeam.integrate.gpu.integrate_gpu` -- (the others get status ``SKIPPED``) and
   converts the per-lane summaries back to SI: final and peak ``|q_1|`` [m], final and peak tip
   deflection [m], peak ``|tau|`` [N m], the settling time of ``q_theta`` [s], the shaped energy
   E-hat of eq. (17) at the start and at the end [J] (the controller's own
   :meth:`~microbeam.control.ControlledLagrangian.energy`) and their ratio, the final state,
   step counts and optionally coarse trajectories.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass
from functools import partial

import numpy as np

from microbeam.closed_loop import ClosedLoop, nondim_system
from microbeam.control.certificate import check_gains, degenerate_designs
from microbeam.control.gains import Gains
from microbeam.control.lagrangian import ControlledLagrangian, design_controlled_lagrangian
from microbeam.errors import ConfigError
from microbeam.integrate import Status, integrate_batch
from microbeam.model.assembly import HubBeamModel
from microbeam.model.plant import Plant
from microbeam.sweep.outputs import ChunkResult, output_variables
from microbeam.sweep.spec.reader import GAIN_NAMES, SweepSpec

__all__ = ["ENGINE_CHUNK", "SweepSystems", "assemble", "evaluate_block", "evaluate_chunk"]

#: Largest number of lanes per work item of the engine's parallel loop (fastest on the
#: benchmark machine, docs/benchmarks.md); smaller blocks use smaller items so that every
#: Numba thread gets about four.
ENGINE_CHUNK = 256
_MIN_ENGINE_CHUNK = 16


def _engine_chunk(lanes: int) -> int:
    """Lanes per engine work item for a block of ``lanes`` lanes."""
    import numba

    per_item = -(-lanes // (4 * numba.get_num_threads()))
    return int(min(ENGINE_CHUNK, max(_MIN_ENGINE_CHUNK, per_item)))


@dataclass(frozen=True, eq=False)
class SweepSystems:
    """The closed loops of ``U`` unique parameter rows of a sweep block.

    Attributes
    ----------
    valid : numpy.ndarray
        ``(U,)`` whether the gains satisfy eqs. (22)-(26) on the design model (and the law
        is defined); only these rows are designed and integrated.
    rows : numpy.ndarray
        ``(V,)`` indices of the valid rows.
    omega1 : numpy.ndarray
        ``(U,)`` first locked-hub frequency of every row's plant [rad/s].
    controller : ControlledLagrangian or None
        The ``V`` controllers of the valid rows (a batch), None if there are none.
    loop : ClosedLoop or None
        Their closed loops (plant batch or one shared plant, law batch of ``V``).
    """

    valid: np.ndarray
    rows: np.ndarray
    omega1: np.ndarray
    controller: ControlledLagrangian | None
    loop: ClosedLoop | None

    def lane_values(self, values: float | np.ndarray, vrow: np.ndarray) -> np.ndarray:
        """Per-lane values ``(L, ...)`` of a quantity of the loop's plants (per valid row, or shared).

        Parameters
        ----------
        values : float or numpy.ndarray
            A scale of :attr:`loop` (``(V, ...)`` for a batch of plants, unbatched for one
            shared plant).
        vrow : numpy.ndarray
            ``(L,)`` valid-row index of each lane.

        Returns
        -------
        numpy.ndarray
            ``(L, ...)`` values.
        """
        a = np.asarray(values, dtype=float)
        return a[vrow] if self.loop.plant.batch_shape else np.broadcast_to(a, (vrow.size, *a.shape))


def assemble(spec: SweepSpec, params: dict[str, np.ndarray]) -> SweepSystems:
    """Build the closed loops of ``U`` parameter rows with the one physics path (module docstring).

    Parameters
    ----------
    spec : SweepSpec
        The sweep (plant modes, theory, nominal device, device-change targets).
    params : dict of str to numpy.ndarray
        ``(U,)`` arrays: every gain of :data:`~microbeam.sweep.spec.reader.GAIN_NAMES` and the
        ``d_<parameter>`` relative changes of the spec's device dimensions.

    Returns
    -------
    SweepSystems
        Validity, plant frequencies, controllers and closed loops.
    """
    U = np.asarray(params[GAIN_NAMES[0]]).size
    plant_d, design_d = {}, {}
    for d in spec.device_dimensions:
        plant_d[d.parameter] = np.asarray(params[d.name], dtype=float)
        if d.target == "both":
            design_d[d.parameter] = plant_d[d.parameter]
    design_device = spec.nominal.with_changes(design_d).broadcast_to((U,))
    design = HubBeamModel.from_device(design_device, spec.design_spec)
    gains = Gains(abar=(params["abar1"], params["abar2"], params["abar3"]), epsbar=params["epsbar"],
                  omegabar=params["omegabar"])
    singular, zero_d = degenerate_designs(design, gains.to_si(design))
    valid = np.asarray(check_gains(design, gains).valid) & ~np.asarray(singular) & ~np.asarray(zero_d)
    rows = np.flatnonzero(valid)
    plant = Plant.from_device(spec.nominal, spec.plant_spec).with_changes(plant_d)
    omega1 = np.broadcast_to(plant.model.omega1, (U,))
    if rows.size == 0:
        return SweepSystems(valid=valid, rows=rows, omega1=omega1, controller=None, loop=None)
    ctrl = design_controlled_lagrangian(design.take(rows), gains.take(rows), check=False)
    loop = nondim_system(plant.take(rows), ctrl.feedback_law(spec.n_modes))
    return SweepSystems(valid=valid, rows=rows, omega1=omega1, controller=ctrl, loop=loop)


def _unique_rows(spec: SweepSpec, inputs: dict[str, np.ndarray]) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Deduplicate the parameter rows (gains and device changes) of a block."""
    names = [*GAIN_NAMES, *(d.name for d in spec.device_dimensions)]
    B = inputs[GAIN_NAMES[0]].size
    varied = [k for k in names if not np.all(inputs[k] == inputs[k][0])] if B else []
    if not varied:
        return {k: inputs[k][:1].copy() for k in names}, np.zeros(B, dtype=np.int64)
    rows = np.stack([inputs[k] for k in varied], axis=1)
    _, first, inverse = np.unique(rows, axis=0, return_index=True, return_inverse=True)
    params = {k: inputs[k][first] for k in names}
    return params, inverse.reshape(-1)


def _engine(spec: SweepSpec, lanes: int):
    """The engine of the spec's method and device: ``run(system, y0, t_end, band=, t_coarse=None)``."""
    if spec.method == "rk4-fixed":
        from microbeam.integrate.fixed import integrate_fixed

        def fixed(system, y0, t_end, band, t_coarse=None):
            if t_coarse is not None:
                raise ConfigError('solver.coarse_points needs an adaptive method (dense output); use '
                                  'method = "dopri5" or "dop853" with coarse_points.')
            return integrate_fixed(system, y0, t_end, steps_per_period=spec.steps_per_period,
                                   options=spec.solver_options, band=band)

        return fixed
    if spec.device == "gpu":
        from microbeam.integrate.gpu import integrate_gpu

        return partial(integrate_gpu, options=spec.solver_options)
    return partial(integrate_batch, options=spec.solver_options, chunk=_engine_chunk(lanes))


def _design_coordinates(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The controller's measured coordinates (q_1, q_theta) and rates of SI plant states (..., 2n)."""
    n = x.shape[-1] // 2
    return x[..., [0, n - 1]], x[..., [n, 2 * n - 1]]


def evaluate_block(spec: SweepSpec, inputs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Integrate a block of samples and return their SI summaries.

    Parameters
    ----------
    spec : SweepSpec
        The sweep.
    inputs : dict of str to numpy.ndarray
        The samples' inputs, as from :meth:`SweepSpec.inputs` (one array per dimension).

    Returns
    -------
    dict of str to numpy.ndarray
        One array per :func:`~microbeam.sweep.outputs.output_variables` entry (without
        ``evaluated_index``).
    """
    B = inputs[GAIN_NAMES[0]].size
    n = spec.n_modes + 1
    params, row = _unique_rows(spec, inputs)
    sw = assemble(spec, params)
    valid = sw.valid[row]
    lanes = np.flatnonzero(valid)
    t_end_nd = (np.full(B, 2.0 * math.pi * spec.periods) if spec.periods is not None
                else spec.t_end * np.abs(sw.omega1[row]))
    out = {k: np.full((B, *v["shape"]), v["fill"], dtype=v["dtype"])
           for k, v in output_variables(spec).items() if k != "evaluated_index"}
    out["valid_gains"][:] = valid
    out["status"][:] = Status.SKIPPED
    out["omega1"][:] = sw.omega1[row]
    out["t_end"][:] = t_end_nd / np.abs(sw.omega1[row])
    if lanes.size:
        position = np.full(sw.valid.size, -1)
        position[sw.rows] = np.arange(sw.rows.size)
        vrow = position[row[lanes]]  # index of each valid lane's row among the valid rows
        ctrl = sw.controller.take(vrow)
        sc = sw.loop.scales
        lane_scale = sw.lane_values(sc.state, vrow)
        x0 = np.zeros((lanes.size, 2 * n))
        x0[:, 0] = inputs["q_f0"][lanes]
        x0[:, n - 1] = inputs["q_theta0"][lanes]
        out["energy_initial"][lanes] = ctrl.energy(*_design_coordinates(x0))
        system = sw.loop.system.take(vrow)
        band = spec.settling_band / sw.lane_values(sc.angle, vrow)
        te = t_end_nd[lanes]
        engine = _engine(spec, lanes.size)
        if not spec.coarse_points:
            parts = [(np.arange(lanes.size), engine(system, x0 / lane_scale, te, band=band))]
        else:
            parts = []
            for t in np.unique(te):
                sel = np.flatnonzero(te == t)
                grid = np.linspace(0.0, t, spec.coarse_points)
                parts.append((sel, engine(system.take(sel), x0[sel] / lane_scale[sel], te[sel],
                                          band=band[sel], t_coarse=grid)))
        h, ts = sw.lane_values(sc.length, vrow), sw.lane_values(sc.time, vrow)
        tq = sw.lane_values(sc.torque, vrow)
        for sel, summ in parts:
            g = lanes[sel]
            out["status"][g] = summ.status
            out["t_final"][g] = summ.t_final * ts[sel]
            for name, value in (("q_f_final", summ.q0_final), ("q_f_peak", summ.q0_peak),
                                ("tip_final", summ.tip_final), ("tip_peak", summ.tip_peak)):
                out[name][g] = value * h[sel]
            out["tau_peak"][g] = summ.tau_peak * tq[sel]
            out["settling_time"][g] = summ.settling_time * ts[sel]
            xf = summ.y_final * lane_scale[sel]
            out["x_final"][g] = xf
            out["energy_final"][g] = ctrl.take(sel).energy(*_design_coordinates(xf))
            out["n_accepted"][g] = summ.n_accepted
            out["n_rejected"][g] = summ.n_rejected
            out["n_fev"][g] = summ.n_fev
            if spec.coarse_points:
                out["x_coarse"][g] = summ.y_coarse * lane_scale[sel][:, None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        out["energy_ratio"][:] = out["energy_final"] / out["energy_initial"]
    st = out["status"]
    out["diverged"][:] = Status.diverged_mask(st)
    out["stable"][:] = (st == Status.SUCCESS) & (out["energy_ratio"] < 1.0)
    return out


def evaluate_chunk(spec: SweepSpec, chunk: int) -> ChunkResult:
    """Evaluate chunk ``chunk`` of a sweep (its inputs are regenerated from the spec).

    Parameters
    ----------
    spec : SweepSpec
        The sweep.
    chunk : int
        Chunk index, ``0 <= chunk < spec.n_chunks``.

    Returns
    -------
    ChunkResult
        The outputs, including ``evaluated_index`` (the sample indices).
    """
    import numba

    t0 = time.perf_counter()
    start, stop = spec.chunk_bounds(chunk)
    outputs = evaluate_block(spec, spec.inputs(start, stop))
    outputs = {"evaluated_index": np.arange(start, stop, dtype=np.int64), **outputs}
    return ChunkResult(chunk=int(chunk), start=start, stop=stop, outputs=outputs,
                       seconds=time.perf_counter() - t0, pid=os.getpid(), threads=numba.get_num_threads())
