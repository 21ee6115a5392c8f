"""The one system type of the engines: a polynomial closed loop, single or batched (nondimensional).

:class:`PolySystem` holds the arrays of the vector field of :mod:`microbeam.integrate.rhs`
for one closed loop or ``B`` of them along a leading batch axis: the scalar and GPU engines
take one, the lane-batched engine a batch, the linearisation (:meth:`PolySystem.state_matrix`) both.

Field shapes, for ``n`` coordinates: ``Minv``, ``K`` and the optional damping ``D`` ``(n, n)``;
``C`` ``(n, n, n, n)``; ``b``, ``kq``, ``kv``, ``qref``, ``cm``, ``tip`` ``(n,)``; ``kc``, ``tau0``
scalars. The optional fields of a configuration-dependent mass matrix (``N = n - 1`` modes): ``M0``,
``Kc`` ``(N, N)``, ``mb`` ``(N,)``, ``J0`` scalar, ``Ct`` ``(N, N, N)``, ``Et``, ``Z`` ``(N, N, N, N)``
and the switches ``alpha``, ``beta`` in {0, 1} (equations in :func:`~microbeam.integrate.rhs.rhs_full_np`);
an optional :class:`~microbeam.integrate.profile.HubProfile` prescribes the hub motion. A batched
system has a leading axis ``B`` on some fields; a field given without it (or with a batch axis of
length 1) is shared by every lane and stored as a zero-stride broadcast view, which costs no
memory. C-contiguous float64 inputs are not copied (large sweeps would double their
memory), so do not modify them afterwards.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from microbeam.batch import take_value
from microbeam.docstrings import filldoc
from microbeam.errors import ParameterError
from microbeam.integrate.linear import state_matrix
from microbeam.integrate.profile import HubProfile
from microbeam.integrate.rhs import rhs_full_np, rhs_np, torque_np
from microbeam.integrate.system_pack import (
    BASE_NAMES,
    INERT_NAMES,
    as_float_array,
    check_finite,
    check_mass,
    check_switches,
    field_hint,
    inertia_defaults,
    lane_shapes,
    pack_rows,
)

__all__ = ["PolyParams", "PolySystem"]

#: The parameters in the order of :meth:`PolySystem.params` (the numpy references' ``params``).
PolyParams = tuple

_NAMES = BASE_NAMES


@dataclass(frozen=True, eq=False)
class PolySystem:
    """Arrays of one closed loop, or of ``B`` closed loops (see the module docstring).

    Parameters
    ----------
    Minv : array_like, shape (n, n) or (B, n, n)
        Inverse of the (nondimensional) mass matrix.
    K : array_like, shape (n, n) or (B, n, n)
        Linear stiffness matrix.
    C : array_like, shape (n, n, n, n) or (B, n, n, n, n)
        Cubic stiffness tensor, ``cubic(q)_r = sum C[r, s, t, u] q_s q_t q_u``.
    b : array_like, shape (n,) or (B, n)
        Input vector of the torque.
    kq, kv : array_like, shape (n,) or (B, n)
        Position and velocity feedback gains.
    qref : array_like, shape (n,) or (B, n)
        Reference configuration of the position feedback.
    cm : array_like, shape (n,) or (B, n)
        Combination of coordinates entering the cubic feedback term.
    kc, tau0 : float or array_like of shape (B,)
        Cubic feedback gain and torque offset.
    tip : array_like, shape (n,) or (B, n), optional
        Tip-deflection row (tip deflection ``= tip @ q``); default zeros.
    D : array_like, shape (n, n) or (B, n, n), optional
        Damping matrix, the force ``-D v`` (:attr:`~microbeam.model.assembly.HubBeamModel.damping`);
        default None: undamped.
    M0, mb, J0, Kc, Ct, Et, Z : array_like, optional
        Configuration-dependent mass matrix and inertial tensors (module docstring); default
        None, the constant mass ``Minv^-1``. ``M0``, ``mb``, ``J0`` come together; the
        others default to zeros. With ``alpha = beta = 0`` the constant blocks must equal
        ``Minv^-1`` and the engines use ``Minv``.
    alpha, beta : {0, 1}, optional
        Switches of the centrifugal (``alpha``) and foreshortening (``beta``) terms:
        ``(0, 0)`` constant mass (``paper``), ``(1, 0)`` conventional, ``(1, 1)`` full.
    profile : HubProfile, optional
        Prescribed hub motion (the hub row is then not integrated and no feedback acts).

    Raises
    ------
    ParameterError
        If a shape does not match ``n = Minv.shape[-1]``, the batch lengths differ, or an
        entry is not finite.
    """

    Minv: np.ndarray
    K: np.ndarray
    C: np.ndarray
    b: np.ndarray
    kq: np.ndarray
    kv: np.ndarray
    qref: np.ndarray
    cm: np.ndarray
    kc: Any
    tau0: Any
    tip: Any = None
    D: Any = None
    M0: Any = None
    mb: Any = None
    J0: Any = None
    Kc: Any = None
    Ct: Any = None
    Et: Any = None
    Z: Any = None
    alpha: Any = 0
    beta: Any = 0
    profile: HubProfile | None = None

    def __post_init__(self) -> None:
        minv = as_float_array("Minv", self.Minv, "the inverse mass matrix")
        if minv.ndim not in (2, 3) or minv.shape[-1] != minv.shape[-2] or minv.shape[-1] < 1:
            raise ParameterError(
                f"Minv has shape {minv.shape} but a square (n, n) matrix (or a (B, n, n) stack) with "
                "n >= 1 is required; pass the inverse mass matrix of the n generalised coordinates."
            )
        n = minv.shape[-1]
        shapes = lane_shapes(n)
        raw = {f.name: getattr(self, f.name) for f in fields(self)}
        if raw["tip"] is None:
            raw["tip"] = np.zeros(n)
        alpha, beta = check_switches(self.alpha, self.beta, self.profile)
        object.__setattr__(self, "alpha", alpha)
        object.__setattr__(self, "beta", beta)
        names = _NAMES + (("D",) if raw["D"] is not None else ()) + inertia_defaults(
            raw, n, bool(self.alpha or self.beta), self.profile is not None)
        arrays: dict[str, np.ndarray] = {}
        batched = False
        for name in names:
            arr = as_float_array(name, raw[name], field_hint(name, n))
            lane = shapes[name]
            if arr.shape == lane:
                pass
            elif arr.ndim == len(lane) + 1 and arr.shape[1:] == lane and arr.shape[0] >= 1:
                batched = True
            else:
                raise ParameterError(
                    f"{name} has shape {arr.shape} but shape {lane} (or (B, *{lane}) for a batch) is "
                    f"required; pass {field_hint(name, n)}."
                )
            arrays[name] = arr
        lengths = {k: a.shape[0] for k, a in arrays.items() if a.ndim == len(shapes[k]) + 1}
        sizes = {b for b in lengths.values() if b > 1}
        if len(sizes) > 1:
            detail = ", ".join(f"{k}: {b}" for k, b in lengths.items())
            raise ParameterError(
                f"the batched fields have different batch lengths ({detail}); give every "
                "batched field the same leading length B (or no batch axis to share it)."
            )
        batch = sizes.pop() if sizes else 1
        for name, arr in arrays.items():
            lane_batched = arr.ndim == len(shapes[name]) + 1
            check_finite(name, arr, lane_batched)
            if batched:
                if not lane_batched:
                    arr = arr[np.newaxis]
                if arr.shape[0] == batch:
                    out = np.ascontiguousarray(arr).view()
                    out.setflags(write=False)
                else:
                    out = np.broadcast_to(np.ascontiguousarray(arr), (batch, *shapes[name]))
            else:
                out = np.array(arr, dtype=np.float64, order="C") if arr.ndim else np.float64(arr)
                if out.ndim:
                    out.setflags(write=False)
            object.__setattr__(self, name, out if out.ndim or batched else float(out))
        if self.profile is not None and np.ndim(self.profile.params) == 2 and \
                self.profile.params.shape[0] != (batch if batched else 0):
            raise ParameterError(
                f"the hub profile has {self.profile.params.shape[0]} rows of parameters but the system has "
                f"{batch if batched else 1} lane(s); give one row per lane or one shared row."
            )
        if self.M0 is not None:
            check_mass(self.Minv, self.M0, self.mb, self.J0)

    # ------------------------------------------------------------------------------------
    @property
    def n(self) -> int:
        """Number of generalised coordinates ``n = N + 1``."""
        return int(np.shape(self.Minv)[-1])

    @property
    def n_states(self) -> int:
        """Size ``2n`` of the state ``y = [q, v]``."""
        return 2 * self.n

    @property
    def batch_shape(self) -> tuple[int, ...]:
        """``()`` for one system, ``(B,)`` for a batch."""
        return tuple(np.shape(self.Minv)[:-2])

    @property
    def batch_size(self) -> int:
        """Number of lanes ``B`` (1 for an unbatched system)."""
        return int(np.prod(self.batch_shape, dtype=np.int64))

    __len__ = batch_size.fget

    def _require_single(self, what: str) -> None:
        if self.batch_shape:
            raise ParameterError(f"{what} needs one system but this one is a batch of {self.batch_size}; "
                                 "take one lane with system.lane(i).")

    def params(self) -> PolyParams:
        """Parameters of one system in the argument order of the compiled ``rhs`` and ``torque``.

        Returns
        -------
        tuple
            ``(Minv, K, C, b, kq, kv, qref, cm, kc, tau0)``.
        """
        self._require_single("params()")
        return tuple(getattr(self, name) for name in _NAMES[:10])

    @filldoc
    def lane(self, i: int) -> PolySystem:
        """The unbatched system of lane ``i``.

        Parameters
        ----------
        {lane}

        Returns
        -------
        PolySystem
            That lane's closed loop.
        """
        if not self.batch_shape:
            raise ParameterError("lane() needs a batched system; this one is a single closed loop.")
        return PolySystem(**{name: np.asarray(getattr(self, name))[i] for name in self._field_names()},
                          **self._switches(None if self.profile is None else self.profile.lane(i)))

    def _field_names(self) -> tuple[str, ...]:
        return _NAMES + (("D",) if self.D is not None else ()) + (INERT_NAMES if self.M0 is not None else ())

    def _switches(self, profile: HubProfile | None) -> dict[str, Any]:
        return {"alpha": self.alpha, "beta": self.beta, "profile": profile}

    @property
    def variable_mass(self) -> bool:
        """Whether the mass matrix depends on the configuration (``alpha`` or ``beta`` is 1)."""
        return bool(self.alpha or self.beta)

    @property
    def constant_mass(self) -> bool:
        """Whether the engines integrate ``v' = Minv f`` (no variable mass, no prescribed hub)."""
        return not self.variable_mass and self.profile is None

    def take(self, index: ArrayLike) -> PolySystem:
        """The lanes ``index`` of a batch (shared fields stay shared, without copies).

        Parameters
        ----------
        index : array_like of int
            Lane indices (repetitions allowed).

        Returns
        -------
        PolySystem
            The batch of those lanes.
        """
        if not self.batch_shape:
            raise ParameterError("take() needs a batched system; this one is a single closed loop.")
        idx = np.asarray(index, dtype=np.int64).reshape(-1)
        one_lane = idx.size > 0 and bool(np.all(idx == idx[0]))  # every lane the same: share it
        out = {}
        for name in self._field_names():
            a = np.asarray(getattr(self, name))
            if a.ndim == 0:
                out[name] = float(a)
            elif name in ("kc", "tau0"):  # always indexed (cheap), so the result stays a batch
                out[name] = take_value(a, idx)
            elif one_lane or (a.strides[0] == 0 and a.shape[0] > 1):
                out[name] = a[idx[0]] if one_lane else a[0]  # one lane, broadcast without copies
            else:
                out[name] = take_value(a, idx)
        return PolySystem(**out, **self._switches(None if self.profile is None else self.profile.take(idx)))

    @classmethod
    def stack(
        cls, systems: list[PolySystem] | tuple[PolySystem, ...], tip: ArrayLike | None = None
    ) -> PolySystem:
        """Stack unbatched systems into a batch.

        Parameters
        ----------
        systems : sequence of PolySystem
            Lanes, all unbatched with the same ``n``.
        tip : array_like, shape (B, n) or (n,), optional
            Tip rows of the batch, replacing those of the systems.

        Returns
        -------
        PolySystem
            The batch.
        """
        ns = {s.n for s in systems}
        if not ns:
            raise ParameterError("systems is empty; pass at least one PolySystem.")
        if len(ns) != 1:
            raise ParameterError(f"the systems have different sizes n = {sorted(ns)}; stack only systems "
                                 "with the same number of coordinates.")
        for s in systems:
            s._require_single("stack()")
        first = systems[0]
        kinds = {(s.M0 is None, s.alpha, s.beta, s.profile and s.profile.kind, s.D is None) for s in systems}
        if len(kinds) != 1:
            raise ParameterError("the systems differ in their mass model, damping or hub profile; stack only "
                                 "systems with the same alpha, beta, profile kind, M0 or not and D or not.")
        fields_ = {name: np.stack([np.asarray(getattr(s, name)) for s in systems])
                   for name in first._field_names()}
        if tip is not None:
            fields_["tip"] = tip
        profile = first.profile
        if profile is not None and profile.compiled:
            profile = HubProfile(profile.kind, np.stack([s.profile.params for s in systems]))
        return cls(**fields_, **first._switches(profile))

    @cached_property
    def packed(self) -> tuple:
        """The system packed for the compiled kernels (:func:`~microbeam.integrate.system_pack.pack_rows`).

        Every float field is ``(B or 1, size)`` (one row when shared by every lane, so that a
        large shared tensor is stored once); computed once per system.

        Returns
        -------
        tuple
            ``(ints, Minv, K, lin, cmat, monos, pairs, inert, prof)``.
        """
        if self.profile is not None and not self.profile.compiled:
            raise ParameterError(
                "a callable hub profile runs with the scipy methods only; pass method='scipy-DOP853' "
                "(or another scipy method), or use a coded HubProfile (constant_rate, spin_up, slew)."
            )
        out = pack_rows(self)
        for a in out:
            a.setflags(write=False)
        return out

    # ------------------------------------------------------------------------------------
    def rhs_np(self, t: float, y: ArrayLike) -> np.ndarray:
        """Right-hand side in pure numpy, signature of :func:`scipy.integrate.solve_ivp`.

        Parameters
        ----------
        t : float
            Nondimensional time (used by a prescribed hub motion only).
        y : array_like, shape (2n,)
            State ``[q, v]``.

        Returns
        -------
        ndarray, shape (2n,)
            ``y'`` (derivative with respect to nondimensional time).
        """
        if self.constant_mass:
            return rhs_np(y, self.params(), self.D)
        return rhs_full_np(t, y, self)[0]

    def torque_np(self, Y: ArrayLike) -> np.ndarray | float:
        """Torque of one state or of a stack of states (:func:`~microbeam.integrate.rhs.torque_np`).

        Parameters
        ----------
        Y : array_like, shape (m, 2n) or (2n,)
            States ``[q, v]`` (nondimensional).

        Returns
        -------
        ndarray or float
            The nondimensional torque.
        """
        return torque_np(Y, self.params())

    def state_matrix(self) -> np.ndarray:
        """Jacobian of the vector field at the set point ``q = qref, v = 0`` (single or batched).

        See :func:`microbeam.integrate.linear.state_matrix` (constant-mass systems).

        Returns
        -------
        numpy.ndarray
            ``(..., 2n, 2n)`` nondimensional state matrices.
        """
        return state_matrix(self)
