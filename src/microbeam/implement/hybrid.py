"""Hybrid nonlinear simulation: the continuous plant of eq. (4) under a sampled, delayed, saturated law.

Between samples the nonlinear plant (its own device, modes, theory and kinetics, the
configuration-dependent mass matrix of the ``full`` kinetics included) is integrated with a
fixed number of classic Runge-Kutta 4 steps (the tableau :data:`~microbeam.integrate.rk_methods.RK4`)
of the right-hand side every engine compiles; at the samples the
controller reads its sensors (noise, ADC quantisation), estimates the state (observer) or reads
it exactly, evaluates the law of eq. (15) including its cubic term, saturates and quantises the
torque and holds it after the computation delay. The inner loop is one compiled function
(:mod:`microbeam.implement.kernel`); :class:`HybridSetup` prepares its arrays once, so Monte
Carlo chains reuse them. Without noise, delay or saturation and at a high rate the run tends to
:func:`microbeam.simulate.simulate` of the continuous loop (first order in ``T``: the hold acts
like a delay ``T/2``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from microbeam.closed_loop import Controller
from microbeam.docstrings import filldoc
from microbeam.errors import ParameterError
from microbeam.implement.implementation import Implementation, check_count
from microbeam.implement.kernel import HybridParams, hybrid_kernel
from microbeam.implement.loop import DigitalLoop, digital_loop
from microbeam.implement.trajectory import HybridResult, hybrid_dataset
from microbeam.integrate import DEFAULT_OPTIONS, Status
from microbeam.integrate.rk_codegen import FIXED_MARKERS
from microbeam.integrate.rk_methods import RK4
from microbeam.integrate.scalar import single_pack, variant
from microbeam.integrate.system_pack import KernelSystem
from microbeam.model.assembly import HubBeamModel
from microbeam.model.plant import Plant, as_plant

__all__ = ["MAX_SAMPLES", "HybridSetup", "hybrid_setup", "simulate_hybrid"]

#: Most samples of one run (the states are stored at every sample).
MAX_SAMPLES = 20_000_000
#: Default RK4 step: ``omega_max h <= STEP_ANGLE`` for the fastest open-loop mode of the plant.
STEP_ANGLE = 0.05


@dataclass(frozen=True, eq=False)
class HybridSetup:
    """The kernel's arrays for one plant, controller and implementation (build with :func:`hybrid_setup`).

    Attributes
    ----------
    loop : DigitalLoop
        The linearised sampled loop (observer, output rows, units).
    plant : Plant
        The plant.
    controller : Controller
        The controller.
    substeps : int
        RK4 steps per period.
    plant_packed : KernelSystem
        The plant's equations of motion (eq. 4, its kinetics) with zero feedback, packed.
    law_packed : KernelSystem
        The law's closed loop, packed (the law of eq. 15 is its feedback row).
    params : HybridParams
        The other kernel inputs (module :mod:`~microbeam.implement.kernel`).
    law_torque_unit : float
        Torque unit of the law [N m].
    """

    loop: DigitalLoop
    plant: Plant
    controller: Controller
    substeps: int
    plant_packed: KernelSystem
    law_packed: KernelSystem
    params: HybridParams
    law_torque_unit: float

    @property
    def impl(self) -> Implementation:
        """The implementation."""
        return self.loop.impl

    def run(
        self, x0: np.ndarray, n_samples: int, rng: np.random.Generator, estimate0: np.ndarray | None = None
    ) -> tuple:
        """Run ``n_samples`` samples from the nondimensional plant state ``x0``.

        Parameters
        ----------
        x0 : numpy.ndarray
            ``(2n,)`` plant state in the plant's units.
        n_samples : int
            Samples to run.
        rng : numpy.random.Generator
            Source of the sensor and driver noise.
        estimate0 : numpy.ndarray, optional
            Initial estimate in the design model's units (default zero).

        Returns
        -------
        tuple
            ``(status, n_done, states, estimates, commanded, sent, measured)`` (kernel units).
        """
        loop = self.loop
        ny = loop.c_plant.shape[0]
        nd = loop.design.n_states if loop.design is not None else 1
        ev = rng.standard_normal((n_samples, ny)) if ny else np.zeros((n_samples, 0))
        eu = rng.standard_normal(n_samples)
        xh0 = np.zeros(nd) if estimate0 is None else np.asarray(estimate0, dtype=float)
        ys = np.zeros((n_samples + 1, x0.size))
        xhs = np.zeros((n_samples + 1, nd))
        ucmd, usent = np.full(n_samples, np.nan), np.full(n_samples, np.nan)
        yms = np.full((n_samples, ny), np.nan)
        status, n_done = hybrid_kernel(
            FIXED_MARKERS[RK4.name],
            variant(self.loop.plant.plant_system),
            np.asarray(x0, dtype=float),
            xh0,
            self.plant_packed,
            self.law_packed,
            self.params,
            ev,
            eu,
            ys,
            xhs,
            ucmd,
            usent,
            yms,
        )
        return Status(int(status)), int(n_done), ys, xhs, ucmd, usent, yms


@filldoc
def hybrid_setup(
    plant: Plant | HubBeamModel,
    controller: Controller,
    impl: Implementation,
    *,
    substeps: int | None = None,
    linear: bool = False,
    bound: float | None = None,
) -> HybridSetup:
    """Prepare the compiled loop's arrays (validated first).

    Parameters
    ----------
    {plant_digital}
    {controller_any}
    {impl_full}
    substeps : int, optional
        RK4 steps per period (>= 1); default ``ceil(omega_max T / 0.05)`` with omega_max the
        fastest open-loop mode of the plant.
    linear : bool
        Drop the cubic stiffness and the cubic feedback term (the linearised loop, for checks).
    bound : float, optional
        Divergence bound on the nondimensional state (default that of the engines, 1e3).

    Returns
    -------
    HybridSetup
        The arrays.
    """
    if substeps is not None:
        substeps = check_count("substeps", substeps, 1)
    bound = DEFAULT_OPTIONS.bound if bound is None else float(bound)
    if not bound > 0:
        raise ParameterError(f"bound = {bound!r} must be > 0 (nondimensional state).")
    p = as_plant(plant)
    loop = digital_loop(p, controller, impl)
    pl = loop.plant
    period = impl.period_s / pl.time_unit
    if substeps is None:
        omega = float(np.max(np.abs(pl.open_loop_eigenvalues))) * pl.time_unit
        substeps = max(1, math.ceil(omega * period / STEP_ANGLE))
    d, theta = impl.whole_and_fraction
    n1 = max(1, round(theta * substeps)) if theta > 0 else 0
    n2 = max(1, substeps - n1)
    sysp = pl.plant_system
    if sysp.profile is not None:
        raise ParameterError(
            "the hybrid simulation closes the loop through the hub torque; this plant prescribes the "
            "hub motion: run it without a hub profile."
        )
    zero = np.zeros(sysp.n)
    open_plant = replace(sysp, qref=zero, cm=zero, kc=0.0, tau0=0.0)
    if linear:
        open_plant = replace(open_plant, C=np.zeros_like(np.asarray(sysp.C)))
    if loop.observer is None:
        law_loop, tq = pl, pl.torque_unit
        obs = (np.zeros((1, 1)), np.zeros(1), np.zeros(1), np.zeros((1, 0)), np.zeros((0, 1)))
    else:
        law_loop, tq = loop.design, loop.design.torque_unit
        sd, o = loop.design_sampled, loop.observer
        obs = (
            np.ascontiguousarray(sd.phi),
            np.ascontiguousarray(sd.gamma0),
            np.ascontiguousarray(sd.gamma1),
            np.ascontiguousarray(o.gain),
            np.ascontiguousarray(o.c),
        )
    law_sys = law_loop.law_system
    law_cubic = np.ascontiguousarray(
        np.asarray(law_loop.plant_system.C)[-1] - np.asarray(law_sys.C)[-1]
    )
    if linear:
        law_sys, law_cubic = replace(law_sys, kc=0.0), np.zeros_like(law_cubic)
    noise = impl.noise
    names = impl.reads
    if noise is None:
        sig_v = dq_v = np.zeros(len(names))
        lim_v = np.full(len(names), np.inf)
        sig_u = dq_u = 0.0
        lim_u = math.inf
    else:
        sig_v = np.array([noise.sensor_density(s) * math.sqrt(impl.rate_hz / 2) for s in names])
        dq_v = np.array([noise.adc_step(s) for s in names])
        lim_v = np.array([noise.sensor_range(s) if noise.adc_bits is not None else np.inf for s in names])
        sig_u = noise.torque * math.sqrt(impl.rate_hz / 2) / tq
        dq_u = noise.dac_step(impl.tau_max) / tq
        lim_u = noise.dac_range(impl.tau_max) / tq if noise.dac_bits is not None else math.inf
    tau_max = math.inf if impl.tau_max is None else impl.tau_max / tq
    phi, g0, g1, gain, cd = obs
    params = HybridParams(
        n_stages=RK4.n_stages,
        h1=float(theta * period / max(n1, 1)),
        n1=int(n1),
        h2=float((1.0 - theta) * period / n2),
        n2=int(n2),
        observe=loop.observer is not None,
        u_to_plant=float(tq / pl.torque_unit),
        law_cubic=law_cubic,
        cy=np.ascontiguousarray(loop.c_plant, dtype=float),
        sig_v=sig_v.astype(float),
        dq_v=dq_v.astype(float),
        lim_v=lim_v.astype(float),
        phi=phi,
        g0=g0,
        g1=g1,
        gain=gain,
        cd=cd,
        d=int(d),
        frac=bool(theta > 0),
        tau_max=float(tau_max),
        dq_u=float(dq_u),
        lim_u=float(lim_u),
        sig_u=float(sig_u),
        bound=bound,
    )
    return HybridSetup(
        loop=loop, plant=p, controller=controller, substeps=int(substeps),
        plant_packed=single_pack(open_plant), law_packed=single_pack(law_sys), params=params,
        law_torque_unit=tq,
    )


def _check_run(x0, n_state: int, t_end: float, rate: float) -> tuple[np.ndarray, int]:
    x0 = np.asarray(x0, dtype=float)
    if x0.shape != (n_state,):
        raise ParameterError(
            f"x0 has shape {x0.shape} but the plant's state has {n_state} entries; build it "
            "with microbeam.simulate.initial_state(plant, ...)."
        )
    if not np.all(np.isfinite(x0)):
        raise ParameterError(f"All components of the initial state x0 must be finite; got {x0.tolist()}.")
    if isinstance(t_end, bool) or not (
        isinstance(t_end, int | float | np.floating) and math.isfinite(t_end) and t_end > 0
    ):
        raise ParameterError(f"t_end = {t_end!r} s must be finite and > 0.")
    n = round(t_end * rate)
    if n < 1:
        raise ParameterError(
            f"t_end = {t_end!r} s is shorter than one sample (T = {1 / rate:.3g} s); "
            "lengthen t_end or raise the rate."
        )
    if n > MAX_SAMPLES:
        raise ParameterError(f"t_end * f_s = {n} samples exceeds {MAX_SAMPLES}; shorten t_end.")
    return x0, int(n)


def simulate_hybrid(
    plant: Plant | HubBeamModel,
    controller: Controller,
    impl: Implementation,
    x0: np.ndarray,
    t_end: float,
    *,
    substeps: int | None = None,
    linear: bool = False,
    estimate0: np.ndarray | None = None,
    bound: float | None = None,
) -> HybridResult:
    """Simulate the continuous nonlinear plant under the sampled controller of ``impl``.

    Parameters
    ----------
    plant : Plant or HubBeamModel
        One plant (eq. 4, its own N and theory).
    controller : Controller
        Any controller of :mod:`microbeam.control` (the law of eq. 15 for the CL).
    impl : Implementation
        Rate, delay, sensors, observer, noise (seeded by ``impl.seed``), saturation.
    x0 : array_like
        ``(2(N+1),)`` initial plant state [m, rad, m/s, rad/s].
    t_end : float
        Horizon [s]; ``round(t_end f_s)`` samples are run.
    substeps : int, optional
        RK4 steps per period (default from the fastest plant mode, :func:`hybrid_setup`).
    linear : bool
        Simulate the linearised loop (no cubic terms).
    estimate0 : array_like, optional
        Initial estimate ``(q_f, q_theta, qdot_f, qdot_theta)`` of the observer [SI]; default zero.
    bound : float, optional
        Divergence bound (nondimensional, default 1e3).

    Returns
    -------
    HybridResult
        ``q_f`` (time, mode) [m], ``q_theta`` [rad], ``qdot_f``, ``qdot_theta``,
        ``tip_deflection`` [m], ``tau_command`` (the law's torque before saturation), ``tau_sent``
        (saturated, quantised) [N m], ``energy`` (the controller's Lyapunov function on the plant
        state, E-hat of eq. 17 for the CL) [J], with an observer ``measurement`` (time, sensor) and
        the estimates; attributes record the implementation, plant, controller, status.
    """
    p = as_plant(plant)
    x0, n = _check_run(x0, 2 * p.model.n_dof, t_end, impl.rate_hz)
    setup = hybrid_setup(p, controller, impl, substeps=substeps, linear=linear, bound=bound)
    loop = setup.loop
    xh0 = None
    if estimate0 is not None:
        if loop.design is None:
            raise ParameterError("estimate0 is given but observer = 'none' has no estimate; drop estimate0.")
        estimate0 = np.asarray(estimate0, dtype=float)
        if estimate0.shape != (loop.design.n_states,) or not np.all(np.isfinite(estimate0)):
            raise ParameterError(
                f"estimate0 = {estimate0.tolist()} must be {loop.design.n_states} finite "
                "numbers (q_f, q_theta, qdot_f, qdot_theta of the design model)."
            )
        xh0 = estimate0 / loop.design.state_unit
    status, n_done, ys, xhs, ucmd, usent, yms = setup.run(
        x0 / loop.plant.state_unit, n, np.random.default_rng(impl.seed), xh0
    )
    arrays = (n_done, ys, xhs, ucmd, usent, yms)
    ds = hybrid_dataset(
        setup.loop,
        setup.plant,
        setup.controller,
        setup.law_torque_unit,
        setup.substeps,
        status,
        arrays,
        t_end,
    )
    return HybridResult(dataset=ds, impl=impl)
