"""The sampled closed loop of a digital implementation, linearised: ``z[k+1] = F z[k] + G nu[k]``.

Built from the exact discretisation (:mod:`microbeam.implement.sampling`) of the plant's linear
loop (:func:`~microbeam.implement.continuous.linear_loop`) and, with an observer, of the design
model's. Per sample the noise ``nu = (v_1 .. v_ny, q_u, n_u)`` enters: the sensor noise ``v``
(plus ADC quantisation, as additive white noise ``Delta^2/12``), the DAC quantisation ``q_u``
(known to the controller: it is part of the command it sent) and the driver noise ``n_u``
(held with the command), all in SI and independent, with variances ``sigma`` (per sample).

* Exact state (``observer = "none"``): ``z = (x_p, registers)``, ``u[k] = K x_p[k]`` (eq. 15
  linearised, in the plant's coordinates), ``F = Aa + Ba K Sx``.
* Observer: ``z = (x_p, plant registers, xh, controller registers)`` with the predictor of
  :mod:`microbeam.implement.observer` on the design model, ``u[k] = K_d xh[k]``:

      F = [[Aa_p,         c Ba_p K_d Sx_d            ],
           [Lx C_p Sx_p,  Aa_d + Ba_d K_d Sx_d - Lx C_d Sx_d]],

  ``c`` the ratio of the torque units of the design model and the plant. When the plant is
  the design model the eigenvalues of F are those of the state-feedback loop, of
  ``Phi - L C`` and ``r`` zeros (the separation principle); a plant error couples them.

The loop is stable if and only if ``rho(F) < 1``; the rows ``tip_row`` and ``torque_row`` give
the tip deflection [m] and the commanded torque [N m] at the sample instants.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from microbeam.closed_loop import Controller
from microbeam.implement.continuous import LinearLoop, design_loop, linear_loop
from microbeam.implement.implementation import Implementation
from microbeam.implement.noisespec import NoiseSpec
from microbeam.implement.observer import Observer, check_detectable, kalman_gain, luenberger_gain
from microbeam.implement.sampling import SampledPlant, sample, spectral_radius, state_feedback
from microbeam.implement.sensors import output_rows
from microbeam.model.assembly import HubBeamModel
from microbeam.model.plant import Plant, as_plant
from microbeam.record import Record

__all__ = ["DigitalLoop", "design_observer", "digital_loop"]


@dataclass(frozen=True, eq=False, repr=False)
class DigitalLoop(Record):
    """Linearised sampled loop of a plant under a digitally implemented controller.

    Attributes
    ----------
    impl : Implementation
        Rate, delay, sensors, observer, noise.
    plant : LinearLoop
        The plant's continuous linear loop (its units).
    plant_sampled : SampledPlant
        The plant sampled with the delay.
    design : LinearLoop or None
        The design model's linear loop (with an observer).
    design_sampled : SampledPlant or None
        The design model sampled (with an observer).
    observer : Observer or None
        The observer.
    c_plant : numpy.ndarray
        ``(n_y, 2n)`` SI outputs on the plant's nondimensional state.
    f : numpy.ndarray
        ``(n_z, n_z)`` loop matrix.
    g : numpy.ndarray
        ``(n_z, n_nu)`` noise input matrix (SI noise).
    noise_names : tuple of str
        The noise inputs (columns of ``g``): the sensors read, ``"dac"``, ``"torque"``.
    noise_variance : numpy.ndarray
        ``(n_nu,)`` per-sample variances (SI).
    tip_row, torque_row : numpy.ndarray
        ``(n_z,)`` tip deflection [m] and commanded torque [N m] at the samples.
    """

    impl: Implementation
    plant: LinearLoop
    plant_sampled: SampledPlant
    design: LinearLoop | None
    design_sampled: SampledPlant | None
    observer: Observer | None
    c_plant: np.ndarray
    f: np.ndarray
    g: np.ndarray
    noise_names: tuple[str, ...]
    noise_variance: np.ndarray
    tip_row: np.ndarray
    torque_row: np.ndarray

    @property
    def eigenvalues(self) -> np.ndarray:
        """Eigenvalues of F, by decreasing modulus."""
        ev = np.linalg.eigvals(self.f)
        return ev[np.argsort(-np.abs(ev), kind="stable")]

    @property
    def spectral_radius(self) -> float:
        """``rho(F)``."""
        return spectral_radius(self.f)

    @property
    def stable(self) -> bool:
        """``rho(F) < 1``: the linearised sampled loop is asymptotically stable."""
        return self.spectral_radius < 1.0

    @property
    def decay_rate(self) -> float:
        """Per-time decay rate ``f_s ln rho`` [1/s] (tends to max Re lambda as f_s grows)."""
        return self.impl.rate_hz * math.log(self.spectral_radius)

    def to_dict(self) -> dict:
        """JSON-friendly summary: stability, spectral radius, decay rate, noise inputs, the implementation
        (the matrices stay on the object)."""
        return {"stable": self.stable, "spectral_radius": self.spectral_radius,
                "decay_rate_per_s": self.decay_rate, "noise_inputs": list(self.noise_names),
                **self.impl.to_dict()}

    def separated_eigenvalues(self) -> np.ndarray:
        """Eigenvalues the separation principle predicts: state feedback, ``Phi - L C``, register zeros.

        Returns
        -------
        numpy.ndarray
            By decreasing modulus (equal to :attr:`eigenvalues` when the plant is the design model).
        """
        if self.observer is None:
            return self.eigenvalues
        sd = self.design_sampled
        ev = np.concatenate(
            [
                np.linalg.eigvals(state_feedback(sd, self.design.k)),
                self.observer.poles,
                np.zeros(sd.n_registers),
            ]
        )
        return ev[np.argsort(-np.abs(ev), kind="stable")]


def design_observer(
    design: LinearLoop, sampled: SampledPlant, c: np.ndarray, impl: Implementation
) -> Observer:
    """The observer of ``impl`` on the sampled design model (Kalman or Luenberger).

    Parameters
    ----------
    design : LinearLoop
        The design model's continuous loop.
    sampled : SampledPlant
        It, sampled at ``impl``'s rate and delay.
    c : numpy.ndarray
        ``(n_y, n)`` SI output rows on its nondimensional state.
    impl : Implementation
        Observer kind, sensors, noise (the Kalman filter is designed for the sensor and driver
        noise of ``noise.filled(sensors)``).

    Returns
    -------
    Observer
        The gain on SI outputs and the eigenvalues of ``Phi - L C``.
    """
    check_detectable(sampled.phi, c, impl.sensors)
    model = (impl.noise or NoiseSpec()).filled(impl.sensors)
    r = model.sensor_variances(impl.sensors, impl.rate_hz)
    q = model.torque_variances(impl.rate_hz, impl.tau_max)[1]  # the DAC rounding is known: not in it
    sigma = np.sqrt(r)
    cn = c / sigma[:, None]
    if impl.observer == "kalman":
        gamma = (sampled.gamma0 + sampled.gamma1) / design.torque_unit
        gain_n, _ = kalman_gain(sampled.phi, gamma, cn, q, np.ones(len(r)))
    else:
        lam = np.linalg.eigvals(design.closed)
        period = impl.period_s / design.time_unit
        gain_n = luenberger_gain(sampled.phi, cn, np.exp(impl.observer_speed * lam * period))
    gain = gain_n / sigma[None, :]
    poles = np.linalg.eigvals(sampled.phi - gain @ c)
    return Observer(
        kind=impl.observer,
        gain=gain,
        c=c,
        poles=poles[np.argsort(-np.abs(poles))],
        design_variances=np.append(r, q),
    )


def _positions(rows: np.ndarray, loop: LinearLoop) -> np.ndarray:
    """SI output rows on the coordinates -> rows on the nondimensional state (velocities 0)."""
    n = rows.shape[-1]
    out = np.zeros((rows.shape[0], loop.n_states))
    out[:, :n] = rows * loop.state_unit[:n]
    return out


def digital_loop(
    plant: Plant | HubBeamModel,
    controller: Controller,
    impl: Implementation,
    *,
    loops: tuple[LinearLoop, LinearLoop | None] | None = None,
) -> DigitalLoop:
    """Assemble the linearised sampled loop of ``plant`` under ``controller`` implemented by ``impl``.

    Parameters
    ----------
    plant : Plant or HubBeamModel
        One plant (its own device, modes and theory; the sensors measure it).
    controller : Controller
        Any controller of :mod:`microbeam.control`; an observer runs on ``controller.model``.
    impl : Implementation
        Rate, delay, sensors, observer, noise, saturation.
    loops : tuple of LinearLoop, optional
        ``(linear_loop(plant, controller), design_loop(controller))`` computed beforehand (they do
        not depend on the rate: pass them when evaluating many rates); computed when None.

    Returns
    -------
    DigitalLoop
        ``F``, ``G``, the noise variances and the output rows (module docstring).
    """
    p = as_plant(plant)
    pl, dl = loops if loops is not None else (linear_loop(p, controller), None)
    d, theta = impl.whole_and_fraction
    sp = sample(pl.a, pl.b, impl.period_s / pl.time_unit, d, theta)
    noise = impl.noise or NoiseSpec()
    var_dac, var_drive = noise.torque_variances(impl.rate_hz, impl.tau_max)
    n_p, np_ = pl.n_states, pl.n_states + sp.n_registers
    tip = _positions(output_rows(p.model, ["tip"]), pl)[0]
    c_plant = _positions(output_rows(p.model, impl.reads), pl) if impl.reads else np.zeros((0, n_p))
    col_p = sp.ba / pl.torque_unit
    if impl.observer == "none":
        f = state_feedback(sp, pl.k)
        g = np.stack([col_p, col_p], axis=1)
        tip_row, torque_row = np.zeros(np_), np.zeros(np_)
        tip_row[:n_p] = tip
        torque_row[:n_p] = pl.k * pl.torque_unit
        return DigitalLoop(
            impl=impl,
            plant=pl,
            plant_sampled=sp,
            design=None,
            design_sampled=None,
            observer=None,
            c_plant=c_plant,
            f=f,
            g=g,
            noise_names=("dac", "torque"),
            noise_variance=np.array([var_dac, var_drive]),
            tip_row=tip_row,
            torque_row=torque_row,
        )
    dl = dl if dl is not None else design_loop(controller)
    same = (
        dl.a.shape == pl.a.shape
        and np.array_equal(dl.a, pl.a)
        and np.array_equal(dl.b, pl.b)
        and dl.time_unit == pl.time_unit
    )
    sd = sp if same else sample(dl.a, dl.b, impl.period_s / dl.time_unit, d, theta)
    c_design = _positions(output_rows(controller.model, impl.sensors), dl)
    obs = design_observer(dl, sd, c_design, impl)
    n_d, nd_ = dl.n_states, dl.n_states + sd.n_registers
    f = np.zeros((np_ + nd_, np_ + nd_))
    f[:np_, :np_] = sp.aa
    f[:np_, np_ : np_ + n_d] = (dl.torque_unit / pl.torque_unit) * sp.ba[:, None] * dl.k[None, :]
    f[np_ : np_ + n_d, :n_p] = obs.gain @ c_plant
    f[np_:, np_:] = state_feedback(sd, dl.k)
    f[np_ : np_ + n_d, np_ : np_ + n_d] -= obs.gain @ c_design
    ny = len(impl.sensors)
    g = np.zeros((np_ + nd_, ny + 2))
    g[np_ : np_ + n_d, :ny] = obs.gain
    g[:np_, ny] = col_p
    g[np_:, ny] = sd.ba / dl.torque_unit
    g[:np_, ny + 1] = col_p
    tip_row, torque_row = np.zeros(np_ + nd_), np.zeros(np_ + nd_)
    tip_row[:n_p] = tip
    torque_row[np_ : np_ + n_d] = dl.k * dl.torque_unit
    variances = np.concatenate([noise.sensor_variances(impl.sensors, impl.rate_hz), [var_dac, var_drive]])
    return DigitalLoop(
        impl=impl,
        plant=pl,
        plant_sampled=sp,
        design=dl,
        design_sampled=sd,
        observer=obs,
        c_plant=c_plant,
        f=f,
        g=g,
        noise_names=(*impl.sensors, "dac", "torque"),
        noise_variance=variances,
        tip_row=tip_row,
        torque_row=torque_row,
    )
