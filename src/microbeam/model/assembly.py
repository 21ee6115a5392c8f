"""Rayleigh–Ritz model of the hub–microbeam system (eqs. 1–4, generalised to N modes).

With ``w(x, t) = sum_r phi_r(x/L) q_r(t)`` (eq. 3) and ``q = (q_1, ..., q_N, q_theta)``,
the kinetic energy of eq. (2) gives a *constant* mass matrix

    M_rs = rho A L delta_rs,           M_r,theta = rho A L^2 int_0^1 xi phi_r dxi,
    M_theta,theta = J_h + rho A L^3 / 3,

and the potential energy of eq. (1) (or another theory, :mod:`microbeam.model.theories`)
gives ``U = 1/2 q_f^T K q_f + sum Q_rstu q_r q_s q_t q_u`` with a symmetric
4-index tensor Q. The equations of motion are

    M q'' + [K q_f + 4 Q(q_f, q_f, q_f) + D q_f'; 0] = [0; tau],

which for N = 1 is eq. (4) with ``K1 = K_11`` and ``K2 = -4 Q_1111`` (the stretching
energy is positive, so the force hardens and K2 < 0 in eq. (4)'s ``K1 q_f - K2 q_f^3``).
``D`` is the modal structural damping (:attr:`HubBeamModel.damping`; zero for the paper's model).

The module is a little longer than the package's ~400-line rule: the model class and its
derived quantities (energies, frequencies, summary, figure) are one object.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from microbeam.batch import Batched, generalized_eigvalsh, scalar_or_array
from microbeam.docstrings import filldoc
from microbeam.errors import ParameterError
from microbeam.model.integrals import ModalIntegrals, frozen
from microbeam.model.kinetics import InertiaTerms, inertia_terms, mass_matrix_at, stiffness_at_rate
from microbeam.model.params import TABLE1, Device
from microbeam.model.spec import Clamp, Kinetics, ModelSpec, Nonlinearity, Theory, as_model_spec
from microbeam.model.theories import basis_integrals, elastic_tensors

__all__ = ["DEFAULT_SPEC", "HubBeamModel", "generalized_eigvalsh"]

DEFAULT_SPEC = ModelSpec()  #: The paper's model: one mode, eqs. (1)-(2), the stretching cubic, clamped-free.


@dataclass(frozen=True, eq=False)
class HubBeamModel(Batched):
    """Rayleigh–Ritz model of eq. (4) with N clamped-free modes plus the hub angle.

    Build it with :meth:`from_device`. Coordinates are ordered
    ``q = (q_1, ..., q_N, q_theta)``: modal deflections [m] then hub angle [rad]. A
    batched device (:attr:`Device.batch_shape`) gives a batch of models: every matrix
    carries the leading batch axes and every method broadcasts over them.

    Attributes
    ----------
    device : Device
        The device the model was derived from.
    spec : ModelSpec
        Which model: modes N, theory, kinetics, nonlinearity, clamp (also :attr:`n_modes`, ...).
    mass_matrix : numpy.ndarray
        ``(..., N+1, N+1)`` mass matrix M of eq. (4) [kg, kg m, kg m^2]: constant for the
        ``paper`` kinetics, the value at zero deflection ``M(0)`` otherwise
        (:func:`microbeam.model.kinetics.mass_matrix_at` gives ``M(q)``).
    stiffness : numpy.ndarray
        ``(..., N, N)`` linear modal stiffness K [N/m].
    quartic : numpy.ndarray
        ``(..., N, N, N, N)`` symmetric tensor Q [N/m^3] with ``U4 = Q q q q q``.
    tip : numpy.ndarray
        ``(N,)`` mode tip values phi_r(1): tip deflection ``w(L) = tip @ q_f`` [m].
    inertia : InertiaTerms
        The kinetic tensors of :mod:`microbeam.model.kinetics` (M(q), centrifugal and Coriolis terms).
    """

    device: Device
    spec: ModelSpec
    mass_matrix: np.ndarray = field(repr=False)
    stiffness: np.ndarray = field(repr=False)
    quartic: np.ndarray = field(repr=False)
    tip: np.ndarray = field(repr=False)
    inertia: InertiaTerms = field(repr=False)

    _shared_fields = ("tip",)

    @classmethod
    def from_device(cls, device: Device = TABLE1, spec: ModelSpec | int = DEFAULT_SPEC,
                    theory: Theory | str | None = None, *, n_modes: int | None = None,
                    kinetics: Kinetics | str | None = None, nonlinearity: Nonlinearity | str | None = None,
                    clamp: Clamp | str | None = None,
                    integrals: ModalIntegrals | None = None) -> HubBeamModel:
        """Assemble the model of eqs. (1)–(4) for a device.

        Parameters
        ----------
        device : Device, optional
            Device parameters (SI), possibly a batch; default :data:`microbeam.model.params.TABLE1`.
        spec : ModelSpec, optional
            Modes N (eq. 3), theory, kinetics, nonlinearity and clamp; default ``ModelSpec()``, the
            paper's model (one mode, eqs. 1-2). The ``kong`` clamp takes one device at a time (its
            basis depends on the device's length scales).
        theory, n_modes, kinetics, nonlinearity, clamp : optional
            The loose form of the signature before :class:`ModelSpec` (``from_device(device, 3,
            "classical", kinetics="full")``; an integer ``spec`` is N): each replaces the spec's field
            (:func:`~microbeam.model.spec.as_model_spec`).
        integrals : ModalIntegrals, optional
            Basis integrals instead of the clamp's own, e.g. enclosed in balls (:mod:`microbeam.certify`).

        Returns
        -------
        HubBeamModel
            The frozen model.
        """
        if not isinstance(device, Device):
            raise ParameterError(f"device must be a microbeam.Device, got {type(device).__name__}; "
                                 "build one with Device(length=..., ...) or load_config(...).")
        spec = as_model_spec(spec, theory, n_modes=n_modes, kinetics=kinetics, nonlinearity=nonlinearity,
                             clamp=clamp)
        n = spec.n_modes
        ints = basis_integrals(device, n, spec.theory, spec.clamp) if integrals is None else integrals
        inertia = inertia_terms(device, n, spec.kinetics, integrals=ints)
        stiffness, quartic = elastic_tensors(device, n, spec.theory, spec.nonlinearity, integrals=ints)
        return cls(
            device=device,
            spec=spec,
            mass_matrix=frozen(mass_matrix_at(inertia, np.zeros(n + 1))),
            stiffness=frozen(stiffness),
            quartic=frozen(quartic),
            tip=ints.tip,
            inertia=inertia,
        )

    def rebuild(self, device: Device | None = None, spec: ModelSpec | None = None, *,
                n_modes: int | None = None) -> HubBeamModel:
        """Re-derive the model for another device, spec or mode count (the rest unchanged).

        Parameters
        ----------
        device : Device, optional
            The new device (default this model's).
        spec : ModelSpec, optional
            The new spec (default this model's).
        n_modes : int, optional
            The new mode count (default the spec's).

        Returns
        -------
        HubBeamModel
            The re-derived model.
        """
        spec = self.spec if spec is None else spec
        spec = spec if n_modes is None else spec.with_modes(n_modes)
        return HubBeamModel.from_device(self.device if device is None else device, spec)

    @property
    def n_modes(self) -> int:
        """Number of flexible modes N (``spec.n_modes``)."""
        return self.spec.n_modes

    @property
    def theory(self) -> Theory:
        """Potential-energy formulation (``spec.theory``)."""
        return self.spec.theory

    @property
    def kinetics(self) -> Kinetics:
        """Kinetic energy (``spec.kinetics``): ``paper`` (eq. 2), ``conventional`` or ``full``."""
        return self.spec.kinetics

    @property
    def nonlinearity(self) -> Nonlinearity:
        """Geometric nonlinearity (``spec.nonlinearity``)."""
        return self.spec.nonlinearity

    @property
    def clamp(self) -> Clamp:
        """Clamp condition of the basis (``spec.clamp``): ``natural`` or ``kong``."""
        return self.spec.clamp

    # ----------------------------------------------------------------------------------------
    @property
    def n_dof(self) -> int:
        """Number of generalised coordinates N + 1."""
        return self.n_modes + 1

    @property
    def batch_shape(self) -> tuple[int, ...]:
        """Batch shape of the device(s): ``()`` for one model."""
        return tuple(self.mass_matrix.shape[:-2])

    @property
    def K1(self) -> float:
        """Linear stiffness K1 of eq. (4) [N/m] (N = 1 only)."""
        self._require_one_mode("K1")
        return scalar_or_array(self.stiffness[..., 0, 0])

    @property
    def K2(self) -> float:
        """Cubic stiffness K2 of eq. (4) [N/m^3], sign convention ``K1 q - K2 q^3`` (N = 1 only).

        Negative for a hardening beam (positive stretching energy).
        """
        self._require_one_mode("K2")
        return scalar_or_array(-4.0 * self.quartic[..., 0, 0, 0, 0])

    def _require_one_mode(self, what: str) -> None:
        if self.n_modes != 1:
            raise ParameterError(
                f"{what} is defined for the one-mode model of eq. (4); this model has "
                f"n_modes = {self.n_modes}. Use .stiffness and .quartic, or n_modes=1."
            )

    @cached_property
    def damping(self) -> np.ndarray:
        """``(..., N, N)`` modal damping matrix D [N s/m]: the flexible rows of eq. (4) gain ``-D qdot_f``.

        ``D = 2 zeta diag(sqrt(K_ii M_ff,ii))`` with zeta = ``device.damping_ratio``, K the linear
        stiffness and M_ff the flexible block of the mass matrix at q = 0 (hub locked). This is exact
        modal damping (each locked-hub mode decays as ``exp(-zeta omega_i t)``) when the assumed modes
        are orthogonal in K and M_ff (the uniform clamped-free beam in its own modes); otherwise it is
        the *definition* of the damping. Batches and arb balls (``np.sqrt`` calls ``.sqrt()``) too.
        """
        kd = np.diagonal(self.stiffness, axis1=-2, axis2=-1)
        md = np.diagonal(self.mass_matrix[..., :-1, :-1], axis1=-2, axis2=-1)
        zeta = np.asarray(self.device.damping_ratio)[..., None]
        diag = 2.0 * zeta * np.sqrt(kd * md)
        return frozen(diag[..., :, None] * np.eye(self.n_modes))

    @property
    def damped(self) -> bool:
        """Whether a beam mode is damped (``device.damping_ratio`` nonzero for some device)."""
        return bool(np.any(np.asarray(self.device.damping_ratio) != 0.0))

    @cached_property
    def cubic_coefficients(self) -> np.ndarray:
        """``(N, N, N, N)`` tensor C = 4 Q: the cubic elastic force is ``C(q, q, q)`` [N/m^3]."""
        return frozen(4.0 * self.quartic)

    # Energies and forces ---------------------------------------------------------------------
    def _split(self, q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if q.shape[-1] != self.n_dof:
            raise ParameterError(
                f"q has {q.shape[-1]} entries in its last axis but the model has "
                f"n_dof = {self.n_dof} (N = {self.n_modes} modes plus the hub angle)."
            )
        return q[..., :-1]

    def elastic_force(self, q: np.ndarray) -> np.ndarray:
        """Generalised elastic force ``g(q) = dU/dq`` of eq. (4) [N, N m].

        Parameters
        ----------
        q : array_like
            ``(..., N+1)`` generalised coordinates [m, rad].

        Returns
        -------
        numpy.ndarray
            ``(..., N+1)``: ``K q_f + 4 Q(q_f, q_f, q_f)`` and 0 for the hub.
        """
        qf = self._split(q)
        force = np.einsum("...rs,...s->...r", self.stiffness, qf) + np.einsum(
            "...rstu,...s,...t,...u->...r", self.cubic_coefficients, qf, qf, qf
        )
        g = np.zeros(np.broadcast_shapes(np.shape(q), (*force.shape[:-1], self.n_dof)))
        g[..., :-1] = force
        return g

    @filldoc
    def potential_energy(self, q: np.ndarray) -> np.ndarray:
        """Potential energy U of eq. (1) in modal coordinates [J].

        {section_q_model}

        Returns
        -------
        numpy.ndarray
            ``1/2 q_f^T K q_f + Q q_f q_f q_f q_f``.
        """
        qf = self._split(q)
        quad = 0.5 * np.einsum("...r,...rs,...s->...", qf, self.stiffness, qf)
        quart = np.einsum("...rstu,...r,...s,...t,...u->...", self.quartic, qf, qf, qf, qf)
        return quad + quart

    @filldoc
    def kinetic_energy(self, qdot: np.ndarray) -> np.ndarray:
        """Kinetic energy T of eq. (2), ``1/2 qdot^T M qdot`` [J].

        {section_qdot_model}

        Returns
        -------
        numpy.ndarray
            The kinetic energy.
        """
        qdot = np.asarray(qdot, dtype=float)
        self._split(qdot)
        return 0.5 * np.einsum("...i,...ij,...j->...", qdot, self.mass_matrix, qdot)

    @filldoc
    def tip_deflection(self, q: np.ndarray) -> np.ndarray:
        """Tip deflection w(L) = sum_r phi_r(L) q_r relative to the hub frame [m] (eq. 3).

        {section_q_model}

        Returns
        -------
        numpy.ndarray
            The tip deflection.
        """
        return self._split(q) @ self.tip

    # Frequencies -----------------------------------------------------------------------------
    @cached_property
    def frequencies_locked(self) -> np.ndarray:
        """Natural frequencies with the hub locked (clamped-free beam) [rad/s], ascending.

        Eigenvalues of ``K v = omega^2 M_ff v`` (linearised eq. 4 with q_theta = 0).
        For the classical theory they equal ``(beta_r L)^2 sqrt(EI / (rho A L^4))``.
        Negative eigenvalues (an indefinite ``paper`` stiffness) appear as ``-sqrt(|lambda|)``.
        """
        lam = generalized_eigvalsh(self.stiffness, self.mass_matrix[..., :-1, :-1])
        return frozen(np.sign(lam) * np.sqrt(np.abs(lam)))

    @cached_property
    def frequencies_free_hub(self) -> np.ndarray:
        """Flexible natural frequencies with the hub free (inertia J_h, no torque) [rad/s].

        The N nonzero eigenvalues of ``[[K, 0], [0, 0]] v = omega^2 M v``. With no
        torque the hub row of eq. (4) gives ``qddot_theta = -M_theta,f qddot_f / M_theta,theta``;
        eliminating it leaves ``K v = omega^2 (M_ff - M_f,theta M_theta,f / M_theta,theta) v``,
        whose eigenvalues are exactly those N (the rigid-body mode omega = 0 is removed
        by construction, not by picking the eigenvalue nearest 0). Rayleigh–Ritz bounds:
        they converge from above to :func:`microbeam.model.modes.free_hub_betas` as N grows.
        """
        m = self.mass_matrix
        m_cond = m[..., :-1, :-1] - m[..., :-1, -1:] * m[..., -1:, :-1] / m[..., -1:, -1:]
        lam = generalized_eigvalsh(self.stiffness, 0.5 * (m_cond + np.swapaxes(m_cond, -1, -2)))
        return frozen(np.sign(lam) * np.sqrt(np.abs(lam)))

    @property
    def omega1(self) -> float:
        """First locked-hub natural frequency omega_1 [rad/s] (the time scale of the package)."""
        return scalar_or_array(self.frequencies_locked[..., 0])

    def frequencies_rotating(self, hub_rate: float) -> np.ndarray:
        """In-plane bending frequencies of the beam on a hub driven at the constant rate Omega [rad/s].

        Eigenvalues of ``K_eff(Omega) v = omega^2 M0 v`` with the stiffness of
        :func:`microbeam.model.kinetics.stiffness_at_rate` (hub driven, so the hub angle is not a degree
        of freedom); ascending, an unstable direction as ``-sqrt(|lambda|)``. For the ``paper``
        kinetics they do not depend on Omega.

        Parameters
        ----------
        hub_rate : float
            Omega [rad/s].

        Returns
        -------
        numpy.ndarray
            ``(..., N)`` frequencies [rad/s].
        """
        k = stiffness_at_rate(self.inertia, self.stiffness, float(hub_rate))
        lam = generalized_eigvalsh(k, self.mass_matrix[..., :-1, :-1])
        return frozen(np.sign(lam) * np.sqrt(np.abs(lam)))

    def summary(self, hub_rate: float | None = None) -> dict:
        """Plain-dict summary of the model (SI) used by the CLI's ``--json`` output.

        Parameters
        ----------
        hub_rate : float, optional
            A hub rate [rad/s]: adds ``frequencies_rotating_rad_s``.

        Returns
        -------
        dict
            Device, options, matrices and frequencies.
        """
        out = {
            "device": self.device.to_dict(),
            "theory": str(self.theory),
            "n_modes": self.n_modes,
            "mass_matrix": self.mass_matrix.tolist(),
            "stiffness": self.stiffness.tolist(),
            "damping": self.damping.tolist(),
            "cubic": self.cubic_coefficients.tolist(),
            "quartic_energy": self.quartic.tolist(),
            "frequencies_locked_rad_s": self.frequencies_locked.tolist(),
            "frequencies_locked_hz": (self.frequencies_locked / (2 * math.pi)).tolist(),
            "frequencies_free_hub_rad_s": self.frequencies_free_hub.tolist(),
            "frequencies_free_hub_hz": (self.frequencies_free_hub / (2 * math.pi)).tolist(),
            "kinetics": str(self.kinetics),
            "nonlinearity": str(self.nonlinearity),
            "clamp": str(self.clamp),
        }
        if hub_rate is not None:
            out["hub_rate_rad_s"] = float(hub_rate)
            out["frequencies_rotating_rad_s"] = self.frequencies_rotating(hub_rate).tolist()
        if self.n_modes == 1:
            out["K1"] = self.K1
            out["K2"] = self.K2
        return out

    def plot(self, hub_rate: float | None = None, fig=None):
        """Draw the basis functions and the frequencies against the hub rate
        (:func:`microbeam.figures.model.plot_model`).

        Parameters
        ----------
        hub_rate : float, optional
            Largest hub rate Omega [rad/s] of the frequency panel (default omega_1).
        fig : matplotlib.figure.Figure, optional
            Figure to draw on (two panels are added); default a new figure.

        Returns
        -------
        matplotlib.figure.Figure
            The figure.
        """
        from microbeam.figures.model import plot_model

        return plot_model(self, hub_rate, fig)
