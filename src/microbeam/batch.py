"""Batches of frozen objects: the one selection rule of every batch-capable object of the package.

A :class:`~microbeam.model.params.Device` whose fields are arrays is a batch of devices, and the
models, plants, gains and controllers built from it carry the same leading batch axis
(docs/architecture.md, "One physics path"). :class:`Batched` gives all of them the same
:meth:`~Batched.take`: every array field is indexed along its leading axis, every batched
sub-object takes the same lanes, scalars are shared by all lanes and stay as they are.
"""

from __future__ import annotations

from dataclasses import fields, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from microbeam.docstrings import filldoc

__all__ = ["Batched", "bordered", "column", "generalized_eigvalsh", "inverse", "real_array",
           "scalar_or_array", "take_value"]


@filldoc
def scalar_or_array(x: ArrayLike) -> Any:
    """A Python float for a 0-d value, else the array (the scalar API returns floats).

    {section_x_batch}

    Returns
    -------
    float or numpy.ndarray
        ``float(x)`` when ``x`` is 0-d.
    """
    a = np.asarray(x)
    return float(a) if a.ndim == 0 else a


@filldoc
def column(x: ArrayLike) -> np.ndarray:
    """A value (or an array over a batch) as a float column ``(..., 1)``, broadcasting over a last axis.

    {section_x_batch}

    Returns
    -------
    numpy.ndarray
        ``x[..., None]`` as floats.
    """
    return np.asarray(x, dtype=float)[..., None]


def real_array(x: ArrayLike) -> np.ndarray:
    """``x`` as a float64 array, or unchanged as an object array of balls (validated arithmetic).

    The physics path is written once for floats and for the arb balls of
    :mod:`microbeam.certify`, which enclose it rigorously: a conversion to float would drop
    a ball's radius, so object arrays pass through.

    Parameters
    ----------
    x : array_like
        Real numbers, or an object array (of python-flint ``arb`` balls).

    Returns
    -------
    numpy.ndarray
        ``np.asarray(x, dtype=float)``, or the object array.
    """
    a = np.asarray(x)
    return a if a.dtype == object else np.asarray(a, dtype=float)


def inverse(a: np.ndarray) -> np.ndarray:
    """Inverse of a (batch of) square matrices: ``numpy.linalg.inv``, or Gauss-Jordan on objects.

    Parameters
    ----------
    a : numpy.ndarray
        ``(..., n, n)`` float array, or object array of arb balls or of the differentiating balls
        of :mod:`microbeam.certify` (:func:`real_array`).

    Returns
    -------
    numpy.ndarray
        The inverse(s). On balls, elimination without pivoting (the mass matrix is positive
        definite) encloses every inverse of a matrix in the balls; a pivot ball that contains 0
        raises ``ZeroDivisionError``.
    """
    a = real_array(a)
    if a.dtype != object:
        return np.linalg.inv(a)
    n = a.shape[-1]
    out = np.empty(a.shape, dtype=object)
    for idx in np.ndindex(a.shape[:-2]):
        m = [list(row) + [1.0 if i == j else 0.0 for j in range(n)] for i, row in enumerate(a[idx])]
        for k in range(n):
            piv = m[k][k]
            m[k] = [x / piv for x in m[k]]
            for i in range(n):
                if i != k:
                    f = m[i][k]
                    m[i] = [x - f * y for x, y in zip(m[i], m[k], strict=True)]
        out[idx] = np.array([row[n:] for row in m], dtype=object)
    return out


def generalized_eigvalsh(k: np.ndarray, m: np.ndarray) -> np.ndarray:
    """Eigenvalues of ``K v = lambda M v`` (``M`` SPD), ascending, for stacks ``(..., N, N)``.

    Reduced to a standard symmetric problem with the Cholesky factor of ``M``
    (``L^-1 K L^-T``), which numpy solves batched.

    Parameters
    ----------
    k, m : numpy.ndarray
        ``(..., N, N)`` symmetric ``K`` and symmetric positive definite ``M``.

    Returns
    -------
    numpy.ndarray
        ``(..., N)`` eigenvalues.
    """
    chol = np.linalg.cholesky(m)
    a = np.linalg.solve(chol, k)
    a = np.linalg.solve(chol, np.swapaxes(a, -1, -2))
    return np.linalg.eigvalsh(0.5 * (a + np.swapaxes(a, -1, -2)))


def bordered(ff: np.ndarray, off: np.ndarray, corner: ArrayLike) -> np.ndarray:
    """The symmetric block matrix ``[[ff, off], [off^T, corner]]`` over a batch.

    Parameters
    ----------
    ff : numpy.ndarray
        ``(..., N, N)`` leading block.
    off : numpy.ndarray
        ``(..., N)`` last column (and row) but the corner.
    corner : array_like
        ``(...)`` last diagonal entry.

    Returns
    -------
    numpy.ndarray
        ``(..., N+1, N+1)``, the leading axes broadcast.
    """
    n = ff.shape[-1] + 1
    dtype = np.result_type(np.asarray(ff), np.asarray(off), np.asarray(corner))  # object: balls kept
    out = np.empty((*np.broadcast_shapes(ff.shape[:-2], off.shape[:-1], np.shape(corner)), n, n), dtype)
    out[..., :-1, :-1] = ff
    out[..., :-1, -1] = out[..., -1, :-1] = off
    out[..., -1, -1] = corner
    return out


def take_value(value: Any, index: np.ndarray) -> Any:
    """The lanes ``index`` of one field value (see the module docstring).

    Parameters
    ----------
    value : object
        A field: a :class:`Batched` object, an array with a leading batch axis, a tuple of
        such values, or a scalar (shared by every lane).
    index : numpy.ndarray
        Lane indices.

    Returns
    -------
    object
        The selected lanes (read-only arrays).
    """
    if isinstance(value, Batched):
        return value.take(index)
    if isinstance(value, tuple):
        return tuple(take_value(v, index) for v in value)
    if isinstance(value, np.ndarray) and value.ndim:
        out = value[index]
        out.setflags(write=False)
        return out
    return value


def _batch_shape(value: Any) -> tuple[int, ...]:
    if isinstance(value, Batched):
        return value.batch_shape
    if isinstance(value, tuple):
        return np.broadcast_shapes(*(_batch_shape(v) for v in value)) if value else ()
    return np.shape(value) if isinstance(value, np.ndarray) else ()


class Batched:
    """Mixin of frozen dataclasses that may hold a batch (a leading axis on their arrays).

    By default the batch shape is the common shape of the fields (array fields, batched
    sub-objects, tuples of them); a class whose arrays carry more axes than the batch (a
    stack of matrices) overrides :attr:`batch_shape`. Array fields that never carry the
    batch axis are listed in ``_shared_fields``.
    """

    _shared_fields: tuple[str, ...] = ()

    @property
    def batch_shape(self) -> tuple[int, ...]:
        """The leading batch shape (``()`` for one object)."""
        return np.broadcast_shapes(*(_batch_shape(getattr(self, f.name)) for f in fields(self)
                                     if f.name not in self._shared_fields))

    def take(self, index: ArrayLike):
        """Select lanes of a one-dimensional batch (an unbatched object is returned as is).

        Parameters
        ----------
        index : array_like of int
            Lane indices (repetitions allowed).

        Returns
        -------
        object
            An object of the same type holding the selected lanes.
        """
        if not self.batch_shape:
            return self
        idx = np.asarray(index, dtype=np.int64)
        changes = {f.name: take_value(getattr(self, f.name), idx)
                   for f in fields(self) if f.init and f.name not in self._shared_fields}
        return replace(self, **changes)
