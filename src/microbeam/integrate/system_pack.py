"""Field checks of :class:`~microbeam.integrate.system.PolySystem` and its packing for the kernels.

* :func:`lane_shapes`, :func:`as_float_array`, :func:`check_finite`: the shape and value rules
  of the fields (one place, used by the constructor);
* :func:`cubic_monomials`: the cubic tensor ``C[r, s, t, u]`` as the matrix the kernels
  evaluate: one coefficient per row and distinct monomial ``q_s q_t q_u``, ``s <= t <= u``
  (summed over its distinct permutations: exact for any ``C``), with the pairs ``q_s q_t``
  the monomials share;
* :func:`pack_rows`: every field as rows ``(B or 1, size)`` (one row when shared by all lanes)
  in the layout of :mod:`microbeam.integrate.kernel_rhs`.

Everything is nondimensional.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any, NamedTuple

import numpy as np

from microbeam.errors import ParameterError

__all__ = [
    "BASE_NAMES",
    "INERT_NAMES",
    "KernelSystem",
    "as_float_array",
    "check_finite",
    "check_mass",
    "check_switches",
    "cubic_monomials",
    "field_hint",
    "inertia_defaults",
    "lane_shapes",
    "pack_rows",
]

#: The constant-mass fields, in the order of :meth:`~microbeam.integrate.system.PolySystem.params` (then tip).
BASE_NAMES = ("Minv", "K", "C", "b", "kq", "kv", "qref", "cm", "kc", "tau0", "tip")
#: The optional fields of a configuration-dependent mass matrix (issue 11 plants).
INERT_NAMES = ("M0", "mb", "J0", "Kc", "Ct", "Et", "Z")


class KernelSystem(NamedTuple):
    """One packed system as the compiled kernels take it (a numba record; layout of ``kernel_rhs``).

    The fields are 1-D arrays (one lane) or rows ``(B or 1, size)`` (:func:`pack_rows`).

    Attributes
    ----------
    ints : numpy.ndarray
        ``(n, nmono, npair, mass, profile_kind)`` (int64).
    Minv, K : numpy.ndarray
        Inverse mass and stiffness matrices, flattened ``(n*n,)``; a damped system's ``K`` is
        ``[K, D]`` flattened ``(2*n*n,)`` (the force ``-K q - D v``).
    lin : numpy.ndarray
        ``[b, kq, kv, qref, cm, tip]`` then ``kc, tau0`` (``6n + 2``).
    cmat, monos, pairs : numpy.ndarray
        The cubic force over its monomials (:func:`cubic_monomials`).
    inert : numpy.ndarray
        ``[M0, mb, J0, Kc, Ct, Et, Z, alpha, beta]`` flattened.
    prof : numpy.ndarray
        Parameters of a prescribed hub motion.
    """

    ints: np.ndarray
    Minv: np.ndarray
    K: np.ndarray
    lin: np.ndarray
    cmat: np.ndarray
    monos: np.ndarray
    pairs: np.ndarray
    inert: np.ndarray
    prof: np.ndarray


def lane_shapes(n: int) -> dict[str, tuple[int, ...]]:
    """Shape of every field of one lane with ``n`` coordinates (``N = n - 1`` modes).

    Parameters
    ----------
    n : int
        Number of coordinates.

    Returns
    -------
    dict of str to tuple
        Field name -> shape.
    """
    mat, vec, N = (n, n), (n,), n - 1
    return {"Minv": mat, "K": mat, "D": mat, "C": (n, n, n, n), "b": vec, "kq": vec, "kv": vec, "qref": vec,
            "cm": vec, "kc": (), "tau0": (), "tip": vec, "M0": (N, N), "mb": (N,), "J0": (),
            "Kc": (N, N), "Ct": (N, N, N), "Et": (N, N, N, N), "Z": (N, N, N, N)}


def field_hint(name: str, n: int) -> str:
    """What to pass for field ``name`` (the end of an error message).

    Parameters
    ----------
    name : str
        Field name.
    n : int
        Number of coordinates.
    """
    shape = lane_shapes(n).get(name, ())
    return {
        "Minv": f"the (n, n) = ({n}, {n}) inverse mass matrix",
        "K": f"the (n, n) = ({n}, {n}) stiffness matrix",
        "D": f"the (n, n) = ({n}, {n}) damping matrix (or None: undamped)",
        "C": f"the (n, n, n, n) cubic stiffness tensor with n = {n}",
    }.get(name, "a float" if shape == () else f"an array of shape {shape} (n = {n} coordinates)")


def as_float_array(name: str, value: Any, hint: str) -> np.ndarray:
    """``value`` as a float64 array, or a :class:`ParameterError` naming the field.

    Parameters
    ----------
    name : str
        Field name.
    value : array_like
        The value.
    hint : str
        What to pass instead.
    """
    if isinstance(value, bool):
        raise ParameterError(f"{name} = {value!r} is a boolean; pass {hint}.")
    try:
        return np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ParameterError(
            f"{name} = {value!r} cannot be converted to a float64 array; pass {hint}."
        ) from exc


def check_finite(name: str, arr: np.ndarray, batched: bool) -> None:
    """Refuse a field with a non-finite entry (the message names the lane or the index).

    Parameters
    ----------
    name : str
        Field name.
    arr : numpy.ndarray
        The field.
    batched : bool
        Whether its leading axis is the batch axis.
    """
    if np.all(np.isfinite(arr)):
        return
    bad = tuple(np.argwhere(~np.isfinite(arr))[0])
    if batched:
        raise ParameterError(
            f"{name} contains a non-finite entry in lane {bad[0]}; every parameter must be "
            "finite, so replace NaN/inf by a finite value."
        )
    if arr.ndim == 0:
        raise ParameterError(f"{name} = {float(arr)} must be finite; pass a finite float.")
    raise ParameterError(
        f"{name} contains a non-finite entry ({arr[bad]} at index {bad}); every parameter must be "
        "finite, so replace NaN/inf by a finite value."
    )


def check_switches(alpha: Any, beta: Any, profile: Any) -> tuple[int, int]:
    """Validate the switches ``alpha``, ``beta`` (0 or 1) and the profile's type.

    Parameters
    ----------
    alpha, beta : int
        The switches.
    profile : HubProfile or None
        The prescribed hub motion.

    Returns
    -------
    tuple of int
        ``(alpha, beta)``.
    """
    from microbeam.integrate.profile import HubProfile

    for name, v in (("alpha", alpha), ("beta", beta)):
        if isinstance(v, bool) or v not in (0, 1):
            raise ParameterError(f"{name} = {v!r} must be 0 or 1 (a switch of the inertial terms).")
    if profile is not None and not isinstance(profile, HubProfile):
        raise ParameterError(f"profile = {profile!r} must be a HubProfile, e.g. HubProfile.slew(1.0, 20.0).")
    return int(alpha), int(beta)


def inertia_defaults(raw: dict[str, Any], n: int, variable: bool, profile: bool) -> tuple[str, ...]:
    """Fill in the optional mass fields of ``raw`` (in place); the names to validate.

    Without any of them the system has constant mass (nothing to add), unless a prescribed
    hub motion needs the constant blocks ``M0, mb, J0``: they are then ``Minv^-1``.

    Parameters
    ----------
    raw : dict
        The constructor's field values (updated).
    n : int
        Number of coordinates.
    variable : bool
        Whether ``alpha`` or ``beta`` is 1.
    profile : bool
        Whether a hub motion is prescribed.
    """
    given = [k for k in INERT_NAMES if raw[k] is not None]
    if not given:
        if variable:
            raise ParameterError(
                "alpha/beta switch on the configuration-dependent mass matrix but M0, mb, J0 are "
                "missing; pass them (and Kc, Ct, Et, Z)."
            )
        if not profile:
            return ()
        m = np.linalg.inv(np.asarray(raw["Minv"], dtype=np.float64))  # the constant mass, for the profile
        raw.update(M0=m[..., :-1, :-1], mb=m[..., -1, :-1], J0=m[..., -1, -1])
    missing = [k for k in ("M0", "mb", "J0") if raw[k] is None]
    if missing:
        raise ParameterError(
            f"{', '.join(missing)} missing: a configuration-dependent mass matrix needs M0, mb and J0 "
            f"together (given: {', '.join(given)})."
        )
    shapes = lane_shapes(n)
    for k in ("Kc", "Ct", "Et", "Z"):
        if raw[k] is None:
            raw[k] = np.zeros(shapes[k])
    return INERT_NAMES


def check_mass(minv: np.ndarray, m0: np.ndarray, mb: np.ndarray, j0: Any) -> None:
    """Refuse constant blocks ``[[M0, mb^T], [mb, J0]]`` that are not the inverse of ``Minv``.

    Parameters
    ----------
    minv : numpy.ndarray
        ``(..., n, n)`` inverse mass matrix.
    m0, mb, j0 : array_like
        The constant blocks (``(..., N, N)``, ``(..., N)``, ``(...)``).
    """
    m0, mb, j0 = np.asarray(m0), np.asarray(mb), np.asarray(j0)
    shape = np.broadcast_shapes(m0.shape[:-2], mb.shape[:-1], j0.shape)
    n = minv.shape[-1]
    m = np.empty((*shape, n, n))
    m[..., :-1, :-1] = m0
    m[..., -1, :-1] = mb
    m[..., :-1, -1] = mb
    m[..., -1, -1] = j0
    err = np.max(np.abs(np.asarray(minv) @ m - np.eye(n)), axis=(-1, -2))
    if np.any(err > 1e-8):
        raise ParameterError(
            f"M0, mb, J0 do not match Minv (|Minv M - I| = {float(np.max(err)):.2e}); the constant part "
            "of the mass matrix must be the inverse of Minv, so build both from the same model."
        )


def _distinct_permutations(s: int, t: int, u: int) -> list[tuple[int, int, int]]:
    out: list[tuple[int, int, int]] = []
    for p in ((s, t, u), (s, u, t), (t, s, u), (t, u, s), (u, s, t), (u, t, s)):
        if p not in out:
            out.append(p)
    return out


@lru_cache(maxsize=32)
def _monomial_tables(n: int) -> tuple[list[tuple[int, int, int]], np.ndarray, np.ndarray]:
    """The monomials ``s <= t <= u`` of ``n`` coordinates, flat indices of their distinct permutations."""
    monos = [(s, t, u) for s in range(n) for t in range(s, n) for u in range(t, n)]
    index = np.zeros((len(monos), 6), dtype=np.int64)
    valid = np.zeros((len(monos), 6), dtype=bool)
    for k, (s, t, u) in enumerate(monos):
        for j, (a, b_, c) in enumerate(_distinct_permutations(s, t, u)):
            index[k, j] = (a * n + b_) * n + c
            valid[k, j] = True
    return monos, index, valid


def cubic_monomials(C: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The cubic force ``sum C[r, s, t, u] q_s q_t q_u`` as a matrix over its distinct monomials.

    ``cubic_r = sum_k coef[k n + r] * (q_s q_t) * q_u`` over the monomials ``k = (pair, u)``
    with ``pairs[pair] = (s, t)`` and ``s <= t <= u`` in lexicographic order, the coefficient
    being the sum of ``C[r, s, t, u]`` over the distinct permutations of ``(s, t, u)`` (exact
    for any ``C``). A monomial zero in every row of every lane is dropped, except for
    ``n = 2`` (one mode), where all four (``000, 001, 011, 111``) are kept so that the
    unrolled one-mode right-hand side reads a fixed layout.

    Parameters
    ----------
    C : numpy.ndarray
        ``(R, n, n, n, n)`` tensors (``R`` rows of parameters: 1 when shared).

    Returns
    -------
    pairs : numpy.ndarray
        ``(npair, 2)`` int64 ``(s, t)`` of the pair products the monomials use.
    monos : numpy.ndarray
        ``(nmono, 2)`` int64 ``(pair, u)``.
    coef : numpy.ndarray
        ``(R, nmono * n)`` coefficients, row ``r`` of monomial ``k`` at ``k * n + r``.
    """
    R, n = C.shape[0], C.shape[1]
    monos, perm_index, perm_valid = _monomial_tables(n)
    flat = C.reshape(R, n, n**3)
    acc = flat[:, :, perm_index[:, 0]]  # (R, n, nmono): the permutations summed in order
    for j in range(1, perm_index.shape[1]):
        acc = acc + np.where(perm_valid[:, j], flat[:, :, perm_index[:, j]], 0.0)
    coef = acc.transpose(0, 2, 1)
    keep = np.ones(len(monos), dtype=bool) if n == 2 else np.any(coef != 0.0, axis=(0, 2))
    kept = [monos[k] for k in np.flatnonzero(keep)]
    used_pairs = sorted({m[:2] for m in kept})
    pair_index = {p: i for i, p in enumerate(used_pairs)}
    out_monos = np.array([(pair_index[m[:2]], m[2]) for m in kept], dtype=np.int64).reshape(-1, 2)
    pairs = np.array(used_pairs, dtype=np.int64).reshape(-1, 2)
    return pairs, out_monos, np.ascontiguousarray(coef[:, keep, :].reshape(R, -1))


def _rows(arr: np.ndarray, lane_ndim: int) -> np.ndarray:
    """A field as ``(B or 1, size)`` rows: one row when it is shared (unbatched or zero-stride)."""
    a = np.asarray(arr, dtype=np.float64)
    if a.ndim == lane_ndim:
        a = a[np.newaxis]
    elif a.shape[0] > 1 and a.strides[0] == 0:
        a = a[:1]
    return np.ascontiguousarray(a.reshape(a.shape[0], -1))


def pack_rows(system: Any) -> tuple:
    """The kernels' packing of a (single or batched) system, every float field as rows.

    Parameters
    ----------
    system : PolySystem
        The system.

    Returns
    -------
    tuple
        ``(ints, Minv, K, lin, cmat, monos, pairs, inert, prof)`` as in
        :mod:`microbeam.integrate.kernel_rhs`, with the float fields ``(B or 1, size)``
        and ``monos``, ``pairs`` flattened int64 (shared by every lane).
    """
    n = system.n
    shapes = lane_shapes(n)
    vecs = [_rows(getattr(system, k), 1) for k in ("b", "kq", "kv", "qref", "cm", "tip")]
    vecs += [_rows(getattr(system, k), 0) for k in ("kc", "tau0")]
    rows = {v.shape[0] for v in vecs} - {1}
    B = rows.pop() if rows else 1
    lin = np.concatenate(vecs if B == 1 else [np.broadcast_to(v, (B, v.shape[1])) for v in vecs], axis=1)
    pairs, monos, cmat = cubic_monomials(_rows(system.C, 4).reshape(-1, n, n, n, n))
    N = n - 1
    if system.M0 is not None:
        parts = [_rows(getattr(system, k), len(shapes[k])) for k in INERT_NAMES]
        parts.append(np.array([[float(system.alpha), float(system.beta)]]))
        rb = {p.shape[0] for p in parts} - {1}
        Bi = rb.pop() if rb else 1
        inert = np.concatenate([np.broadcast_to(p, (Bi, p.shape[1])) for p in parts], axis=1)
    else:
        inert = np.zeros((1, 2 * N * N + N + 1 + N**3 + 2 * N**4 + 2))
    prof = np.zeros((1, 2)) if system.profile is None else _rows(system.profile.params, 1)
    ints = np.array([n, monos.shape[0], pairs.shape[0], int(system.variable_mass),
                     0 if system.profile is None else system.profile.code], dtype=np.int64)
    kd = _rows(system.K, 2)
    if system.D is not None:  # the damping rides with the stiffness: [K, D] per row
        dr = _rows(system.D, 2)
        bk = max(kd.shape[0], dr.shape[0])
        kd = np.concatenate([np.broadcast_to(kd, (bk, n * n)), np.broadcast_to(dr, (bk, n * n))], axis=1)
    return (ints, _rows(system.Minv, 2), kd, np.ascontiguousarray(lin), cmat,
            np.ascontiguousarray(monos.reshape(-1)), np.ascontiguousarray(pairs.reshape(-1)),
            np.ascontiguousarray(inert), prof)
