"""Nondimensional modal integrals of the Rayleigh–Ritz assembly (eqs. 1–3), computed once per N.

Every coefficient of the model is a device-dependent factor times one of these integrals
over ``xi = x / L`` in [0, 1] of the clamped-free modes of :mod:`microbeam.model.modes`, so the
integrals depend on the mode count N only and are cached (:func:`modal_integrals`).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from microbeam.batch import real_array
from microbeam.docstrings import filldoc
from microbeam.model.basis import Basis, basis
from microbeam.model.modes import check_n_modes
from microbeam.model.spec import Clamp

__all__ = ["ModalIntegrals", "frozen", "modal_integrals", "symmetrize4"]


def frozen(a: np.ndarray) -> np.ndarray:
    """A read-only float64 copy of ``a``.

    Parameters
    ----------
    a : array_like
        The values.

    Returns
    -------
    numpy.ndarray
        A copy that cannot be written to (an object array of balls stays one,
        :func:`microbeam.batch.real_array`).
    """
    a = np.array(real_array(a))
    a.setflags(write=False)
    return a


def symmetrize4(t: np.ndarray) -> np.ndarray:
    """Average a 4-index tensor (its last four axes) over the 24 permutations of its indices.

    Parameters
    ----------
    t : numpy.ndarray
        ``(..., N, N, N, N)`` tensor.

    Returns
    -------
    numpy.ndarray
        Its fully symmetric part.
    """
    k = t.ndim - 4
    perms = itertools.permutations(range(4))
    return sum(np.transpose(t, (*range(k), *(k + i for i in p))) for p in perms) / 24.0


@dataclass(frozen=True, eq=False)
class ModalIntegrals:
    """Nondimensional modal integrals over xi in [0, 1] (computed once per N).

    Attributes
    ----------
    phi_phi, xi_phi, d2d2, d3d3, d2d4 : numpy.ndarray
        ``int phi_r phi_s``, ``int xi phi_r``, ``int phi_r'' phi_s''``,
        ``int phi_r''' phi_s'''`` and the symmetrised ``int phi_r'' phi_s''''``.
    q1111, q1122, q1113 : numpy.ndarray
        Fully symmetrised ``int phi_r' phi_s' phi_t' phi_u'``,
        ``int phi_r' phi_s' phi_t'' phi_u''`` and ``int phi_r' phi_s' phi_t' phi_u'''``.
    tip : numpy.ndarray
        ``phi_r(1)``, the tip value of each mode.
    phi_int, dd, cf_radius, cf_length : numpy.ndarray
        Integrals of the rotating beam (:mod:`microbeam.model.kinetics`): ``int phi_r``,
        ``int phi_r' phi_s'``, and the centrifugal-stiffening integrals ``int (1 - xi) phi_r' phi_s'``
        (multiplied by the hub radius) and ``int (1 - xi^2)/2 phi_r' phi_s'`` (by the length).
    coriolis : numpy.ndarray
        ``C_rst = int phi_r g_st`` with ``g_st(xi) = int_0^xi phi_s' phi_t'`` (axial foreshortening
        meets transverse motion: Coriolis and gyroscopic terms).
    foreshortening : numpy.ndarray
        ``E_rstu = int g_rs g_tu`` (longitudinal inertia of the foreshortening, not symmetric).
    cf4_radius, cf4_length : numpy.ndarray
        ``int (1 - xi) phi_r' phi_s' phi_t' phi_u'`` and ``int (1 - xi^2)/2 phi_r' phi_s' phi_t' phi_u'``
        (the quartic part of the foreshortening in the centrifugal energy).
    """

    phi_phi: np.ndarray
    xi_phi: np.ndarray
    d2d2: np.ndarray
    d3d3: np.ndarray
    d2d4: np.ndarray
    q1111: np.ndarray
    q1122: np.ndarray
    q1113: np.ndarray
    tip: np.ndarray
    phi_int: np.ndarray
    dd: np.ndarray
    cf_radius: np.ndarray
    cf_length: np.ndarray
    coriolis: np.ndarray
    foreshortening: np.ndarray
    cf4_radius: np.ndarray
    cf4_length: np.ndarray

    @classmethod
    def from_basis(cls, b: Basis) -> ModalIntegrals:
        """Evaluate every integral of a basis by its composite Gauss–Legendre quadrature.

        Parameters
        ----------
        b : Basis
            The sampled basis (:func:`microbeam.model.basis.basis`).

        Returns
        -------
        ModalIntegrals
            The integrals (read-only arrays).
        """
        x, w = b.nodes, b.weights
        p0, p1, p2, p3, p4 = b.shapes

        def two(a: np.ndarray, c: np.ndarray, f: np.ndarray | float = 1.0) -> np.ndarray:
            return (a * (w * f)) @ c.T

        def four(a, c, d, e, f: np.ndarray | float = 1.0) -> np.ndarray:
            return np.einsum("rj,sj,tj,uj,j->rstu", a, c, d, e, w * f, optimize=True)

        g = np.einsum("jk,rsk->rsj", b.cumulative, p1[:, None, :] * p1[None, :, :])  # int_0^xi phi_r' phi_s'
        d2d4 = two(p2, p4)
        root, hub = 1.0 - x, 0.5 * (1.0 - x**2)
        return cls(
            phi_phi=frozen(two(p0, p0)),
            xi_phi=frozen(p0 @ (x * w)),
            d2d2=frozen(two(p2, p2)),
            d3d3=frozen(two(p3, p3)),
            d2d4=frozen(0.5 * (d2d4 + d2d4.T)),
            q1111=frozen(symmetrize4(four(p1, p1, p1, p1))),
            q1122=frozen(symmetrize4(four(p1, p1, p2, p2))),
            q1113=frozen(symmetrize4(four(p1, p1, p1, p3))),
            tip=frozen(b.tip),
            phi_int=frozen(p0 @ w),
            dd=frozen(two(p1, p1)),
            cf_radius=frozen(two(p1, p1, root)),
            cf_length=frozen(two(p1, p1, hub)),
            coriolis=frozen(np.einsum("rj,stj,j->rst", p0, g, w, optimize=True)),
            foreshortening=frozen(np.einsum("rsj,tuj,j->rstu", g, g, w, optimize=True)),
            cf4_radius=frozen(four(p1, p1, p1, p1, root)),
            cf4_length=frozen(four(p1, p1, p1, p1, hub)),
        )


@lru_cache(maxsize=64)
def _integrals(n_modes: int, clamp: str, rho: float | None) -> ModalIntegrals:
    return ModalIntegrals.from_basis(basis(n_modes, clamp, rho))


@filldoc
def modal_integrals(n_modes: int, clamp: str = "natural", rho: float | None = None) -> ModalIntegrals:
    """The modal integrals of a basis (cached: they depend on N, the clamp and rho only).

    Parameters
    ----------
    {n_modes}
    clamp : str
        ``"natural"`` (the clamped-free modes) or ``"kong"`` (:mod:`microbeam.model.basis`).
    rho : float, optional
        Boundary-layer parameter of the ``kong`` basis.

    Returns
    -------
    ModalIntegrals
        The integrals.
    """
    n_modes = check_n_modes(n_modes)
    clamp = Clamp.parse(clamp)
    return _integrals(n_modes, clamp, None if clamp == "natural" else rho)
