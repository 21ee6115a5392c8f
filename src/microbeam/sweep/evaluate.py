"""Evaluate a block of sweep samples with the lane-batched engine and convert the results to SI.

For a block of samples this module

1. assembles, vectorised over the block, the plant model (eqs. 1-4, N modes), the
   one-mode design model, the normalised-to-SI gains (DESIGN.md), the stability
   conditions of eqs. (22)-(26), the controlled-Lagrangian feedback law (eqs. 13-15) and
   the nondimensional closed loop of :func:`microbeam.closed_loop.nondim_system`;
   the parameter rows are deduplicated first, so a block in which only the initial
   condition varies assembles one system and shares it between all lanes (no copies);
2. flags the samples whose gains violate eq. (26) (``valid_gains = False``, status
   :data:`SKIPPED`) and integrates only the others with
   :func:`microbeam.integrate.integrate_batch`;
3. converts the per-lane summaries back to SI: final and peak ``|q_1|`` [m], final and
   peak tip deflection [m], peak ``|tau|`` [N m], the settling time of ``q_theta`` [s],
   the shaped energy E-hat of eq. (17) at the start and at the end [J] and their ratio,
   the final state, step counts and optionally coarse trajectories.

The vectorised assembly repeats, array-wise, the formulas of
:meth:`microbeam.model.HubBeamModel.from_device`, :meth:`microbeam.control.Gains.to_si`,
:func:`microbeam.control.check_gains`,
:meth:`microbeam.control.ControlledLagrangian.feedback_law` and
:func:`microbeam.closed_loop.nondim_system` (the theory coefficients are computed by the
functions of :mod:`microbeam.theories` themselves, applied to arrays). Those scalar
functions are the reference: ``tests/test_sweep_evaluate.py`` checks that both give the
same arrays to round-off for random samples, several theories and N > 1, and that the
sweep's results equal :func:`microbeam.simulate.simulate` for a few samples.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from microbeam.integrate import BatchedPolySystem, integrate_batch
from microbeam.model import modal_integrals
from microbeam.params import PARAMETER_NAMES, Device
from microbeam.sweep.spec import GAIN_NAMES, SweepSpec
from microbeam.theories import THEORIES

__all__ = [
    "SKIPPED",
    "ChunkResult",
    "LaneSystems",
    "assemble",
    "evaluate_block",
    "evaluate_chunk",
    "output_variables",
    "state_labels",
]

#: Status code of a sample whose gains violate eq. (26): it is not integrated.
SKIPPED = -1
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


_DEVICE_FIELDS = (*PARAMETER_NAMES, "poisson_ratio")


class _DeviceArrays:
    """A duck-typed :class:`~microbeam.params.Device` whose fields are arrays.

    The derived properties are Device's own property objects, so the theory functions
    of :mod:`microbeam.theories` evaluate element-wise on it.
    """

    area = Device.area
    second_moment = Device.second_moment
    shear_modulus = Device.shear_modulus
    mass_per_length = Device.mass_per_length
    beam_mass = Device.beam_mass

    def __init__(self, **fields: np.ndarray) -> None:
        for name, value in fields.items():
            setattr(self, name, value)


def _devices(nominal: Device, deltas: dict[str, np.ndarray], count: int) -> _DeviceArrays:
    """Devices ``p = p0 (1 + delta)`` for each row (parameters without a delta stay nominal)."""
    fields = {}
    for name in _DEVICE_FIELDS:
        p0 = getattr(nominal, name)
        fields[name] = p0 * (1.0 + deltas[name]) if name in deltas else np.full(count, p0)
    return _DeviceArrays(**fields)


@dataclass(frozen=True)
class _Models:
    """Rayleigh-Ritz models of ``U`` devices (arrays with a leading axis U), SI units."""

    mass: np.ndarray  # (U, n, n)
    stiffness: np.ndarray  # (U, N, N)
    cubic: np.ndarray  # (U, N, N, N, N), C = 4 Q
    omega1: np.ndarray  # (U,) signed first locked-hub frequency [rad/s]
    tip: np.ndarray  # (N,) mode tip values


def _assemble_models(dev: _DeviceArrays, n_modes: int, theory: str) -> _Models:
    """Array form of :meth:`HubBeamModel.from_device` and :attr:`HubBeamModel.omega1`."""
    ints = modal_integrals(n_modes)
    c = THEORIES[theory](dev)
    L = np.asarray(dev.length, dtype=float)
    rho_a = np.asarray(dev.mass_per_length, dtype=float)
    U, n, N = L.size, n_modes + 1, n_modes

    def col(x: Any, ndim: int) -> np.ndarray:
        a = np.broadcast_to(np.asarray(x, dtype=float), (U,))
        return a.reshape((U,) + (1,) * ndim)

    m = np.empty((U, n, n))
    m[:, :-1, :-1] = col(rho_a * L, 2) * ints.phi_phi
    m[:, :-1, -1] = col(rho_a * L**2, 1) * ints.xi_phi
    m[:, -1, :-1] = m[:, :-1, -1]
    m[:, -1, -1] = dev.hub_inertia + rho_a * L**3 / 3.0
    L2, L3 = col(L, 2), col(L, 2) ** 3
    k = (col(c.c22, 2) * ints.d2d2 + (col(c.c33, 2) * ints.d3d3 + col(c.c24, 2) * ints.d2d4) / L2**2) / L3
    L4 = col(L, 4)
    q = (
        col(c.d1111, 4) * ints.q1111 + (col(c.d1122, 4) * ints.q1122 + col(c.d1113, 4) * ints.q1113) / L4**2
    ) / L4**3
    m = 0.5 * (m + np.swapaxes(m, 1, 2))
    k = 0.5 * (k + np.swapaxes(k, 1, 2))
    mff = m[:, :-1, :-1]
    if N == 1:
        lam = k[:, 0, 0] / mff[:, 0, 0]
    else:  # K v = lam M_ff v  ->  (L^-1 K L^-T) w = lam w with M_ff = L L^T
        chol = np.linalg.cholesky(mff)
        a = np.linalg.solve(chol, k)
        a = np.linalg.solve(chol, np.swapaxes(a, 1, 2))
        lam = np.linalg.eigvalsh(0.5 * (a + np.swapaxes(a, 1, 2)))[:, 0]
    omega1 = np.sign(lam) * np.sqrt(np.abs(lam))
    return _Models(mass=m, stiffness=k, cubic=4.0 * q, omega1=omega1, tip=np.array(ints.tip))


@dataclass(frozen=True)
class LaneSystems:
    """Nondimensional closed loops and SI conversion data of ``U`` unique parameter rows.

    Attributes
    ----------
    valid : numpy.ndarray
        ``(U,)`` whether the gains satisfy eqs. (22)-(26) on the design model.
    Minv, K, C, b, kq, kv, qref, cm, kc, tau0 : numpy.ndarray
        Fields of :class:`~microbeam.integrate.BatchedPolySystem` with a leading axis U
        (nondimensional; NaN-free, zeros for the feedback of invalid rows).
    tip : numpy.ndarray
        ``(n,)`` tip row: tip deflection [h] = ``tip @ q`` (q in units of h).
    state_scale : numpy.ndarray
        ``(U, 2n)`` SI value of one nondimensional state unit.
    time_scale, length_scale, angle_scale, torque_scale : numpy.ndarray
        ``(U,)`` units of time [s], deflection [m], angle [rad] and torque [N m].
    omega1 : numpy.ndarray
        ``(U,)`` first locked-hub frequency of the plant [rad/s].
    m_hat : numpy.ndarray
        ``(U, 2, 2)`` shaped mass matrix M-hat (eq. 10) [kg, kg m, kg m^2].
    K1, K2, D, c, eps : numpy.ndarray
        ``(U,)`` design-model K1 [N/m], K2 [N/m^3], D [-], c [rad/m] and the SI gain
        epsilon [N m/rad^2] of the shaped energy (eqs. 17-19).
    """

    valid: np.ndarray
    Minv: np.ndarray
    K: np.ndarray
    C: np.ndarray
    b: np.ndarray
    kq: np.ndarray
    kv: np.ndarray
    qref: np.ndarray
    cm: np.ndarray
    kc: np.ndarray
    tau0: np.ndarray
    tip: np.ndarray
    state_scale: np.ndarray
    time_scale: np.ndarray
    length_scale: np.ndarray
    angle_scale: np.ndarray
    torque_scale: np.ndarray
    omega1: np.ndarray
    m_hat: np.ndarray
    K1: np.ndarray
    K2: np.ndarray
    D: np.ndarray
    c: np.ndarray
    eps: np.ndarray

    def shaped_energy(self, x: np.ndarray, rows: np.ndarray | slice = slice(None)) -> np.ndarray:
        """Shaped energy E-hat of eq. (17) [J] at SI plant states.

        The controller measures the plant's first modal coordinate and the hub angle
        (:func:`microbeam.feedback.embed_coordinates`), with theta_d = 0.

        Parameters
        ----------
        x : numpy.ndarray
            ``(k, 2n)`` plant states [m, rad, m/s, rad/s].
        rows : numpy.ndarray or slice, optional
            Row of each state (``(k,)`` indices), default all rows in order.

        Returns
        -------
        numpy.ndarray
            ``(k,)`` energies [J] (NaN for rows whose gains are invalid).
        """
        n = x.shape[-1] // 2
        qf, qt, vf, vt = x[..., 0], x[..., n - 1], x[..., n], x[..., 2 * n - 1]
        mh = self.m_hat[rows]
        kin = 0.5 * (mh[:, 0, 0] * vf * vf + 2.0 * mh[:, 0, 1] * vf * vt + mh[:, 1, 1] * vt * vt)
        s = qt - self.c[rows] * qf
        K1, K2, D = self.K1[rows], self.K2[rows], self.D[rows]
        pot = (0.5 * K1 * qf**2 - 0.25 * K2 * qf**4) / D + 0.5 * self.eps[rows] * s**2
        return kin + pot


def assemble(spec: SweepSpec, params: dict[str, np.ndarray]) -> LaneSystems:
    """Build the closed loops of ``U`` parameter rows (vectorised, see the module docstring).

    Parameters
    ----------
    spec : SweepSpec
        The sweep (plant modes, theory, nominal device, device-change targets).
    params : dict of str to numpy.ndarray
        ``(U,)`` arrays: every gain of :data:`~microbeam.sweep.spec.GAIN_NAMES` and the
        ``d_<parameter>`` relative changes of the spec's device dimensions.

    Returns
    -------
    LaneSystems
        The nondimensional systems and SI conversion data.
    """
    U = np.asarray(params[GAIN_NAMES[0]]).size
    N, n = spec.n_modes, spec.n_modes + 1
    plant_d: dict[str, np.ndarray] = {}
    design_d: dict[str, np.ndarray] = {}
    for d in spec.device_dimensions:
        plant_d[d.parameter] = np.asarray(params[d.name], dtype=float)
        if d.target == "both":
            design_d[d.parameter] = plant_d[d.parameter]
    pdev = _devices(spec.nominal, plant_d, U)
    plant = _assemble_models(pdev, N, spec.theory)
    if design_d or plant_d or N != 1:
        design = _assemble_models(_devices(spec.nominal, design_d, U), 1, spec.theory)
    else:
        design = plant

    # ---- gains in SI on the design model (Gains.to_si) and eqs. (22)-(26) (check_gains)
    md = design.mass
    m00, m01, m11 = md[:, 0, 0], md[:, 0, 1], md[:, 1, 1]
    det_m = m00 * m11 - m01 * m01
    i00, i01, i11 = m11 / det_m, -m01 / det_m, m00 / det_m
    w1d = design.omega1
    a1 = params["abar1"] * i00
    a2 = params["abar2"] * i01
    a3 = params["abar3"] * i11
    eps = params["epsbar"] * m11 * w1d**2
    omega = params["omegabar"] * m11 * w1d
    K1 = design.stiffness[:, 0, 0]
    K2 = -design.cubic[:, 0, 0, 0, 0]
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        det = a1 * a3 - a2**2
        D = a1 * m00 + a2 * m01
        cn = a2 * m00 + a3 * m01
        conds = (
            eps * K1 / (D * det),
            eps * K1 * a3 / (D * det),
            K1 / D + eps * cn**2 / D**2,
            eps * K1 / D,
            eps,
            a3,
            det,
            D,
        )
        valid = (K1 > 0) & np.logical_and.reduce([v > 0 for v in conds])
        valid &= ~(np.abs(det) < 1e-14 * np.abs(a1 * a3))
        # ---- controlled-Lagrangian law (ControlledLagrangian.feedback_law), theta_d = 0
        c = cn / D
        mh = np.empty((U, 2, 2))
        mh[:, 0, 0] = a3 / det
        mh[:, 0, 1] = mh[:, 1, 0] = -a2 / det
        mh[:, 1, 1] = a1 / det
        w_hat0 = mh[:, 0, 0] * i01 + mh[:, 0, 1] * i11
        w_hat1 = mh[:, 1, 0] * i01 + mh[:, 1, 1] * i11
        alpha = m01 * a1 + m11 * a2
        beta = m01 * a2 + m11 * a3
        k_s = eps * (alpha * c - beta)
        kq_d0 = -alpha * K1 / D - k_s * c
        kq_d1 = k_s
        kc_si = alpha * K2 / D
    bad = ~valid

    def clean(a: np.ndarray) -> np.ndarray:
        return np.where(bad, 0.0, a)

    # ---- nondimensional plant + law (Scales.from_model, nondim_system)
    h = np.asarray(pdev.thickness, dtype=float)
    Lp = np.asarray(pdev.length, dtype=float)
    angle = h / Lp
    w1 = np.abs(plant.omega1)
    energy = np.asarray(pdev.beam_mass, dtype=float) * w1**2 * h**2
    torque = energy / angle
    s = np.empty((U, n))
    s[:, :N] = h[:, None]
    s[:, N] = angle
    m_nd = (w1**2 / energy)[:, None, None] * (s[:, :, None] * plant.mass * s[:, None, :])
    Minv = np.linalg.inv(m_nd)
    K = np.zeros((U, n, n))
    K[:, :N, :N] = plant.stiffness * (h * h / energy)[:, None, None]
    C = np.zeros((U, n, n, n, n))
    C[:, :N, :N, :N, :N] = plant.cubic * (h**4 / energy)[:, None, None, None, None]
    b = np.zeros(n)
    b[-1] = 1.0
    kq = np.zeros((U, n))
    kq[:, 0] = clean(kq_d0) * s[:, 0] / torque
    kq[:, -1] = clean(kq_d1) * s[:, -1] / torque
    kv = np.zeros((U, n))
    kv[:, 0] = clean(-omega * w_hat0) * s[:, 0] * w1 / torque
    kv[:, -1] = clean(-omega * w_hat1) * s[:, -1] * w1 / torque
    cm = np.zeros((U, n))
    cm[:, 0] = s[:, 0]
    return LaneSystems(
        valid=valid,
        Minv=Minv,
        K=K,
        C=C,
        b=b,
        kq=kq,
        kv=kv,
        qref=np.zeros(n),
        cm=cm,
        kc=clean(kc_si) / torque,
        tau0=np.zeros(U),
        tip=np.append(plant.tip, 0.0),
        state_scale=np.concatenate([s, s * w1[:, None]], axis=1),
        time_scale=1.0 / w1,
        length_scale=h,
        angle_scale=angle,
        torque_scale=torque,
        omega1=plant.omega1,
        m_hat=np.where(bad[:, None, None], np.nan, mh),
        K1=K1,
        K2=K2,
        D=np.where(bad, np.nan, D),
        c=np.where(bad, np.nan, c),
        eps=eps,
    )


# ------------------------------------------------------------------------------------------
# outputs
# ------------------------------------------------------------------------------------------


def state_labels(n_modes: int) -> list[str]:
    """Names of the plant state components.

    Parameters
    ----------
    n_modes : int
        Modes N of the plant.

    Returns
    -------
    list of str
        ``["q_1", ..., "q_N", "q_theta", "qdot_1", ..., "qdot_N", "qdot_theta"]``.
    """
    q = [f"q_{r}" for r in range(1, n_modes + 1)] + ["q_theta"]
    return q + [f"qdot_{x[2:]}" for x in q]


def output_variables(spec: SweepSpec) -> dict[str, dict[str, Any]]:
    """Description of every output variable of a sweep (name -> dtype, extra dims, fill, attrs).

    Parameters
    ----------
    spec : SweepSpec
        The sweep (plant modes, coarse points).

    Returns
    -------
    dict
        ``{name: {"dtype", "dims", "shape", "fill", "units", "long_name"}}``; ``dims``
        and ``shape`` exclude the leading ``sample`` dimension.
    """
    m = 2 * (spec.n_modes + 1)

    def var(dtype, units, long_name, fill=None, dims=(), shape=()):
        if fill is None:
            fill = np.nan if np.dtype(dtype).kind == "f" else -1
        return {
            "dtype": dtype,
            "units": units,
            "long_name": long_name,
            "fill": fill,
            "dims": dims,
            "shape": shape,
        }

    out = {
        "evaluated_index": var("int64", "1", "index of the sample these results were computed for"),
        "status": var(
            "int8",
            "1",
            "-1 skipped (gains violate eq. 26), 0 success, 1 diverged, "
            "2 max_steps, 3 step_underflow, 4 nonfinite",
            fill=-2,
        ),
        "valid_gains": var("bool", "1", "gains satisfy eqs. (22)-(26) on the design model", fill=False),
        "stable": var("bool", "1", "integrated to t_end and the shaped energy decreased", fill=False),
        "diverged": var("bool", "1", "the state left the bound or became non-finite", fill=False),
        "omega1": var("float64", "rad/s", "first locked-hub frequency of the plant"),
        "t_end": var("float64", "s", "horizon of this sample"),
        "t_final": var("float64", "s", "time reached"),
        "q_f_final": var("float64", "m", "|q_1| at t_final"),
        "q_f_peak": var("float64", "m", "max |q_1| over the accepted steps"),
        "tip_final": var("float64", "m", "|tip deflection| at t_final"),
        "tip_peak": var("float64", "m", "max |tip deflection| over the accepted steps"),
        "tau_peak": var("float64", "N m", "max |tau| over the accepted steps"),
        "settling_time": var("float64", "s", "last time |q_theta - theta_d| exceeded the settling band"),
        "energy_initial": var("float64", "J", "shaped energy E-hat (eq. 17) at t = 0"),
        "energy_final": var("float64", "J", "shaped energy E-hat (eq. 17) at t_final"),
        "energy_ratio": var("float64", "1", "energy_final / energy_initial"),
        "n_accepted": var("int64", "1", "accepted steps"),
        "n_rejected": var("int64", "1", "rejected steps"),
        "n_fev": var("int64", "1", "right-hand-side evaluations"),
        "x_final": var(
            "float64", "SI (m, rad, m/s, rad/s)", "plant state at t_final", dims=("state",), shape=(m,)
        ),
    }
    if spec.coarse_points:
        out["x_coarse"] = var(
            "float64",
            "SI (m, rad, m/s, rad/s)",
            "plant state at t = coarse_fraction * t_end (NaN after a stop)",
            dims=("coarse", "state"),
            shape=(spec.coarse_points, m),
        )
    return out


@dataclass(frozen=True)
class ChunkResult:
    """Outputs of one chunk of a sweep.

    Attributes
    ----------
    chunk : int
        Chunk index.
    start, stop : int
        Sample range ``[start, stop)``.
    outputs : dict of str to numpy.ndarray
        One array per :func:`output_variables` entry, leading axis ``stop - start``.
    seconds : float
        Wall time of the evaluation [s].
    pid : int
        Process that evaluated it.
    threads : int
        Numba threads it used.
    """

    chunk: int
    start: int
    stop: int
    outputs: dict[str, np.ndarray]
    seconds: float
    pid: int = 0
    threads: int = 0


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
        One array per :func:`output_variables` entry (without ``evaluated_index``).
    """
    B = inputs[GAIN_NAMES[0]].size
    n = spec.n_modes + 1
    m = 2 * n
    params, inverse = _unique_rows(spec, inputs)
    sys_ = assemble(spec, params)
    U = sys_.valid.size
    row = inverse  # (B,) row of each lane
    valid = sys_.valid[row]
    lanes = np.flatnonzero(valid)
    vrow = row[lanes]
    Bv = lanes.size

    t_scale = sys_.time_scale[row]
    if spec.periods is not None:
        t_end_nd = np.full(B, 2.0 * math.pi * spec.periods)
    else:
        t_end_nd = spec.t_end / t_scale
    x0 = np.zeros((B, m))
    x0[:, 0] = inputs["q_f0"]
    x0[:, n - 1] = inputs["q_theta0"]
    state_scale = sys_.state_scale[row]
    e0 = sys_.shaped_energy(x0, row)

    out = {
        k: np.full((B, *v["shape"]), v["fill"], dtype=v["dtype"])
        for k, v in output_variables(spec).items()
        if k != "evaluated_index"
    }
    out["valid_gains"][:] = valid
    out["status"][:] = SKIPPED
    out["omega1"][:] = sys_.omega1[row]
    out["t_end"][:] = t_end_nd * t_scale
    out["energy_initial"][:] = np.where(valid, e0, np.nan)

    if Bv:
        shared = U == 1
        idx = None if shared else vrow

        def field(name: str) -> np.ndarray:
            a = getattr(sys_, name)
            return a[0] if shared else a[idx]

        batch = BatchedPolySystem(
            Minv=field("Minv"),
            K=field("K"),
            C=field("C"),
            b=sys_.b,
            kq=field("kq"),
            kv=field("kv"),
            qref=sys_.qref,
            cm=field("cm"),
            kc=field("kc"),
            tau0=np.zeros(Bv),
            tip=sys_.tip,
        )
        y0 = x0[lanes] / state_scale[lanes]
        band = spec.settling_band / sys_.angle_scale[vrow]
        te = t_end_nd[lanes]
        kw = dict(
            rtol=spec.rtol,
            atol=spec.atol,
            chunk=_engine_chunk(Bv),
            max_steps=spec.max_steps,
            bound=spec.bound,
        )
        if not spec.coarse_points:
            summ = integrate_batch(batch, y0, te, band=band, **kw)
            parts = [(np.arange(Bv), summ)]
        else:
            parts = []
            for t in np.unique(te):
                sel = np.flatnonzero(te == t)
                sub = batch if sel.size == Bv else _subset(batch, sel)
                grid = np.linspace(0.0, t, spec.coarse_points)
                parts.append(
                    (sel, integrate_batch(sub, y0[sel], te[sel], band=band[sel], t_coarse=grid, **kw))
                )
        for sel, summ in parts:
            g = lanes[sel]
            r = row[g]
            h = sys_.length_scale[r]
            ts = sys_.time_scale[r]
            out["status"][g] = summ.status
            out["t_final"][g] = summ.t_final * ts
            out["q_f_final"][g] = summ.q0_final * h
            out["q_f_peak"][g] = summ.q0_peak * h
            out["tip_final"][g] = summ.tip_final * h
            out["tip_peak"][g] = summ.tip_peak * h
            out["tau_peak"][g] = summ.tau_peak * sys_.torque_scale[r]
            out["settling_time"][g] = summ.settling_time * ts
            xf = summ.y_final * state_scale[g]
            out["x_final"][g] = xf
            out["energy_final"][g] = sys_.shaped_energy(xf, r)
            out["n_accepted"][g] = summ.n_accepted
            out["n_rejected"][g] = summ.n_rejected
            out["n_fev"][g] = summ.n_fev
            if spec.coarse_points:
                out["x_coarse"][g] = summ.y_coarse * state_scale[g][:, None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        out["energy_ratio"][:] = out["energy_final"] / out["energy_initial"]
    st = out["status"]
    out["diverged"][:] = (st == 1) | (st == 4)
    out["stable"][:] = (st == 0) & (out["energy_ratio"] < 1.0)
    return out


def _subset(batch: BatchedPolySystem, sel: np.ndarray) -> BatchedPolySystem:
    fields = {}
    for name in ("Minv", "K", "C", "b", "kq", "kv", "qref", "cm", "kc", "tau0", "tip"):
        a = getattr(batch, name)
        fields[name] = a[0] if a.strides[0] == 0 and name != "tau0" else a[sel]
    return BatchedPolySystem(**fields)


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
    t0 = time.perf_counter()
    start, stop = spec.chunk_bounds(chunk)
    outputs = evaluate_block(spec, spec.inputs(start, stop))
    outputs = {"evaluated_index": np.arange(start, stop, dtype=np.int64), **outputs}
    import numba

    return ChunkResult(
        chunk=int(chunk),
        start=start,
        stop=stop,
        outputs=outputs,
        seconds=time.perf_counter() - t0,
        pid=os.getpid(),
        threads=numba.get_num_threads(),
    )
