"""The assumed-mode basis of eq. (3) and its quadrature: clamped-free modes, or the Kong clamp.

Rayleigh–Ritz imposes exactly what the basis imposes. Two bases are offered (``clamp``):

``natural``
    The N clamped-free Euler–Bernoulli modes of :mod:`microbeam.model.modes` (the paper's choice).
    Every mode has w(0) = w'(0) = 0 and w''(L) = w'''(L) = 0. For the strain-gradient beam
    (energy space H^3) the model converges to the beam with, at the clamp, w = w' = 0 and the
    natural condition ``c33 w'''(0) = 0`` (zero higher-order moment; the curvature w''(0) is free),
    and at the tip w''(L) = 0 (inherited from the basis), ``c22 w'' - c33 w'''' = 0`` and
    ``c33 w''''' - c22 w''' = 0`` (docs/theory/strain_gradient.md).
``kong``
    The higher-order clamp of Kong et al. (2009), w''(0) = 0: the N modes plus the clamp
    boundary-layer function ``b(xi) = (exp(-rho xi) - 1 + rho xi) / rho`` (``b'' = rho e^{-rho xi}``,
    ``rho = L sqrt(c22/c33)``), constrained by ``w''(0) = 0``: ``psi_r = phi_r - phi_r''(0) b / rho``,
    then orthonormalised (``int psi_r psi_s = delta_rs``, Cholesky). It needs c33 > 0 (the
    strain-gradient theory); the layer of width L/rho is resolved by geometric quadrature panels.

:class:`Basis` holds the basis sampled on a composite Gauss–Legendre grid with its weights and
the matrix of the running integral, from which :mod:`microbeam.model.integrals` computes every
modal integral.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from microbeam.errors import ParameterError
from microbeam.model.modes import check_n_modes, mode_shapes
from microbeam.model.spec import Clamp

__all__ = ["Basis", "basis"]

_ORDER = 20  # Gauss-Legendre points per panel


@dataclass(frozen=True, eq=False)
class Basis:
    """An assumed-mode basis sampled on its quadrature grid over ``xi = x / L`` in [0, 1].

    Attributes
    ----------
    clamp : str
        ``"natural"`` or ``"kong"``.
    rho : float or None
        Boundary-layer parameter ``L sqrt(c22/c33)`` of the ``kong`` basis.
    nodes, weights : numpy.ndarray
        Quadrature nodes and weights (``sum(weights * f(nodes)) ~ int_0^1 f``).
    shapes : numpy.ndarray
        ``(5, N, n_nodes)``: ``shapes[k, r]`` is the k-th xi-derivative of basis function r.
    tip : numpy.ndarray
        ``(N,)`` values at xi = 1.
    cumulative : numpy.ndarray
        ``(n_nodes, n_nodes)``: ``cumulative @ f(nodes)`` is ``int_0^{nodes} f``.
    """

    clamp: str
    rho: float | None
    nodes: np.ndarray
    weights: np.ndarray
    shapes: np.ndarray
    tip: np.ndarray
    cumulative: np.ndarray

    @property
    def n_modes(self) -> int:
        """Number of basis functions N."""
        return int(self.shapes.shape[1])


def _grid(edges: tuple[float, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nodes, weights and running-integral matrix of a composite Gauss–Legendre rule on ``edges``."""
    t, wt = np.polynomial.legendre.leggauss(_ORDER)
    vander = np.polynomial.legendre.legvander(t, _ORDER - 1)
    vp = np.polynomial.legendre.legvander(t, _ORDER)
    integ = np.empty_like(vander)  # int_{-1}^{t_i} P_k
    integ[:, 0] = t + 1.0
    for k in range(1, _ORDER):
        integ[:, k] = (vp[:, k + 1] - vp[:, k - 1]) / (2 * k + 1)
    local = integ @ np.linalg.inv(vander)  # running integral of the panel's interpolant
    e = np.asarray(edges)
    half, mid = 0.5 * np.diff(e), 0.5 * (e[1:] + e[:-1])
    nodes = (mid[:, None] + half[:, None] * t[None, :]).ravel()
    weights = (half[:, None] * wt[None, :]).ravel()
    n_p = half.size
    cum = np.zeros((n_p * _ORDER, n_p * _ORDER))
    for p in range(n_p):
        rows = slice(p * _ORDER, (p + 1) * _ORDER)
        cum[rows, rows] = half[p] * local
        cum[rows, : p * _ORDER] = weights[: p * _ORDER]  # the whole earlier panels
    for a in (nodes, weights, cum):
        a.setflags(write=False)
    return nodes, weights, cum


def _edges(n_modes: int, rho: float | None) -> tuple[float, ...]:
    """``max(8, 2N)`` uniform panels, plus geometric panels of sizes 1/(4 rho) ... near the clamp."""
    edges = set(np.linspace(0.0, 1.0, max(8, 2 * n_modes) + 1).tolist())
    if rho is not None:
        d = 0.25 / rho
        while d < 0.5 / max(8, 2 * n_modes):
            edges.add(d)
            d *= 2.0
    return tuple(sorted(edges))


@lru_cache(maxsize=32)
def _basis(n_modes: int, clamp: str, rho: float | None) -> Basis:
    nodes, weights, cum = _grid(_edges(n_modes, rho))
    shapes = mode_shapes(n_modes, nodes)
    tip = mode_shapes(n_modes, np.array([1.0]), 0)[0, :, 0]
    if clamp == "kong":
        e = np.exp(-rho * nodes)
        layer = np.stack([(e - 1.0 + rho * nodes) / rho, 1.0 - e, rho * e, -rho**2 * e, rho**3 * e])
        layer_tip = (math.exp(-rho) - 1.0 + rho) / rho
        curvature = mode_shapes(n_modes, np.array([0.0]), 2)[2, :, 0]  # phi_r''(0)
        shapes = shapes - (curvature / rho)[None, :, None] * layer[:, None, :]
        tip = tip - curvature / rho * layer_tip
        gram = (shapes[0] * weights) @ shapes[0].T
        chol = np.linalg.cholesky(0.5 * (gram + gram.T))
        shapes = np.einsum("rs,ksj->krj", np.linalg.inv(chol), shapes)
        tip = np.linalg.solve(chol, tip)
    for a in (shapes, tip):
        a.setflags(write=False)
    return Basis(clamp=clamp, rho=rho, nodes=nodes, weights=weights, shapes=shapes, tip=tip, cumulative=cum)


def basis(n_modes: int, clamp: str = "natural", rho: float | None = None) -> Basis:
    """The assumed-mode basis of N functions (cached).

    Parameters
    ----------
    n_modes : int
        Number of basis functions N.
    clamp : str
        ``"natural"`` (clamped-free modes) or ``"kong"`` (w''(0) = 0, module docstring).
    rho : float, optional
        ``L sqrt(c22/c33)`` [-], required (and > 0, finite) for ``"kong"``.

    Returns
    -------
    Basis
        The sampled basis.
    """
    n_modes = check_n_modes(n_modes)
    clamp = Clamp.parse(clamp)
    if clamp == "natural":
        return _basis(n_modes, clamp, None)
    if rho is None or not (math.isfinite(rho) and rho > 0):
        raise ParameterError(
            f"clamp='kong' needs a finite boundary-layer parameter rho = L sqrt(c22/c33) > 0, got {rho!r}: "
            "it applies to the strain-gradient theory with nonzero length scales l0 or l1."
        )
    return _basis(n_modes, clamp, float(rho))
