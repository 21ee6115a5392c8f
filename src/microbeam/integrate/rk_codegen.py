"""The stepping arithmetic of every compiled method, generated from its tableau (:data:`RK_METHODS`).

For each method the stage inputs ``y + h sum_j a_sj k_j`` with their right-hand-side
evaluations, the error norm, the matrix ``Q = K^T P`` of the continuous extension and its
evaluation at an output time are written out as Python source with the method's coefficients
as literals, and compiled into the scalar kernel
:func:`~microbeam.integrate.scalar_kernel.rk_core` (and so into the GPU threads): no
coefficient is loaded and no zero is tested in a step, only the loops over the ``m`` states
remain. Measured on the one-mode closed loop with DOP853 this takes the scalar kernel from
62 to 41 us per trajectory (and its dense output at 2001 times from 200 to 84 us) against the
loops over the tableau arrays.

The arithmetic is exactly that of the loops over the tableau arrays that the lane-batched
kernel runs (:mod:`microbeam.integrate.batched_kernel`): the same terms in the same order
(zero stage coefficients skipped; every error and dense-output coefficient kept, zeros
included, so that a non-finite stage is seen as it is there), so a trajectory is the same to
the bit in both engines (tests/integrate checks it). The generated source is the method's
data and nothing else: a method added to :data:`RK_METHODS` gets its functions here.

The method is chosen at compile time by the *type* of a marker (:data:`METHOD_MARKERS`, an
unsigned integer whose width names the method), as the right-hand-side variants are
(:data:`~microbeam.integrate.kernel_rhs.VARIANTS`), so that each method is compiled (and
cached) only when it is used. The cached kernels are keyed on the bytes of this module and of the
tableaux' (:mod:`~microbeam.integrate.kernel_cache`), so an edited tableau recompiles them.

A fixed-step method (:data:`~microbeam.integrate.rk_methods.FIXED_METHODS`) gets one function,
:func:`fixed_step` (its marker :data:`FIXED_MARKERS`): the stages through the same stage
generator, then ``y <- y + h sum_j B_j k_j`` (the weights' row, written like a stage input).
Everything is dimensionless.
"""

from __future__ import annotations

import math

import numpy as np
from numba import types
from numba.extending import overload

from microbeam.integrate.kernel_rhs import rhs_v
from microbeam.integrate.rk_methods import FIXED_METHODS, RK_METHODS, FixedRK, RKMethod

__all__ = ["FIXED_MARKERS", "METHOD_MARKERS", "fixed_step", "generated_fixed_source", "generated_source",
           "rk_dense", "rk_dense_eval", "rk_error", "rk_extra", "rk_stages"]

_WIDTHS = (np.uint8, np.uint16, np.uint32, np.uint64)
if len(RK_METHODS) > len(_WIDTHS):  # pragma: no cover - a developer's slip
    raise RuntimeError("more compiled methods than marker types; add a marker scheme")

#: Compile-time marker of each method (its type selects the generated code).
METHOD_MARKERS: dict[str, np.unsignedinteger] = {
    name: _WIDTHS[i](0) for i, name in enumerate(RK_METHODS)}


def _lit(x: float) -> str:
    """A float literal that round-trips exactly."""
    return repr(float(x))


def _input_lines(rk: RKMethod | FixedRK, s: int, dst: str) -> list[str]:
    """``dst = y + hs * sum_j A[s, j] ks[j]`` (nonzero terms, ascending j)."""
    lines = ["    for i in range(m):", "        acc = 0.0"]
    lines += [f"        acc += {_lit(rk.A[s, j])} * ks[{j}, i]" for j in range(s) if rk.A[s, j] != 0.0]
    return [*lines, f"        {dst}[i] = y[i] + hs * acc"]


def _stage_lines(rk: RKMethod | FixedRK, s: int, dst: str) -> list[str]:
    """Stage ``s``: its input into ``dst`` (:func:`_input_lines`), then ``ks[s] = f(dst)``."""
    return [*_input_lines(rk, s, dst), f"    tau = rhs_v(v, t + {_lit(rk.C[s])} * hs, {dst}, ks[{s}], P, w)"]


def generated_fixed_source(rk: FixedRK) -> str:
    """The Python source of ``fixed_step`` of the fixed-step method ``rk`` (module docstring).

    Parameters
    ----------
    rk : FixedRK
        The method.

    Returns
    -------
    str
        Source defining ``fixed_step(mk, v, t, hs, y, ks, ytmp, P, w, m)``: one step from ``y``
        (updated in place), ``ks`` ``(n_stages, m)`` and ``ytmp`` ``(m,)`` scratch; returns the
        torque of the first stage (at ``t, y``).
    """
    out = ["def fixed_step(mk, v, t, hs, y, ks, ytmp, P, w, m):",
           '    """One step in place; returns the torque at the start of the step."""',
           "    tau0 = rhs_v(v, t, y, ks[0], P, w)"]
    for s in range(1, rk.n_stages):
        out += _stage_lines(rk, s, "ytmp")
    out += _input_lines(rk, rk.n_stages, "y")
    return "\n".join([*out, "    return tau0"]) + "\n"


def generated_source(rk: RKMethod) -> str:
    """The Python source of the five functions of method ``rk`` (see the module docstring).

    Parameters
    ----------
    rk : RKMethod
        The method.

    Returns
    -------
    str
        Source defining ``stages``, ``extra``, ``error``, ``dense`` and ``dense_eval``.
    """
    ns, nd = rk.n_stages, rk.n_dense_stages
    out = ["def stages(mk, v, t, hs, y, ks, ytmp, ynew, P, w, m):",
           '    """Stages 1 .. n_stages (the last is the FSAL stage at y_new); returns its torque."""',
           "    tau = 0.0"]
    for s in range(1, ns + 1):
        out += _stage_lines(rk, s, "ynew" if s == ns else "ytmp")
    out += ["    return tau", "", "",
            "def extra(mk, v, t, hs, y, ks, ytmp, P, w, m):",
            '    """The extra stages of the continuous extension."""',
            "    tau = 0.0"]
    for s in range(ns + 1, nd):
        out += _stage_lines(rk, s, "ytmp")
    out += ["    return tau", "", "",
            "def error(mk, ks, y, ynew, hs, atol, rtol, m):",
            '    """The error norm of the step and whether y_new and f(y_new) are finite."""',
            "    s5 = 0.0", "    s3 = 0.0", "    finite = True", "    for i in range(m):", "        a5 = 0.0"]
    out += [f"        a5 += {_lit(rk.E[j])} * ks[{j}, i]" for j in range(ns + 1)]
    out += ["        sc = atol + rtol * max(abs(y[i]), abs(ynew[i]))"]
    if rk.two_estimators:
        out += ["        a3 = 0.0"]
        out += [f"        a3 += {_lit(rk.E_aux[j])} * ks[{j}, i]" for j in range(ns + 1)]
        out += ["        s5 += (a5 / sc) * (a5 / sc)", "        s3 += (a3 / sc) * (a3 / sc)"]
    else:
        out += ["        r = (a5 * hs) / sc", "        s5 += r * r"]
    out += [f"        if not (math.isfinite(ynew[i]) and math.isfinite(ks[{ns}, i])):",
            "            finite = False"]
    if rk.two_estimators:
        out += ["    err = 0.0 if s5 == 0.0 and s3 == 0.0 else \\",
                "        abs(hs) * s5 / math.sqrt((s5 + 0.01 * s3) * m)"]
    else:
        out += ["    err = math.sqrt(s5 / m)"]
    out += ["    return err, finite", "", "",
            "def dense(mk, ks, qd, m):",
            '    """qd[i, p] = sum_j ks[j, i] P[j, p] (every coefficient, ascending j)."""',
            "    for i in range(m):"]
    for p in range(rk.P.shape[1]):
        out += ["        acc = 0.0"] + [f"        acc += ks[{j}, i] * {_lit(rk.P[j, p])}" for j in range(nd)]
        out += [f"        qd[i, {p}] = acc"]
    out += ["", "",
            "def dense_eval(mk, qd, y, hs, x, out, m):",
            '    """The continuous extension at t + x hs: y + hs f_0 (Q_0 + f_1 (Q_1 + ...))."""',
            "    for i in range(m):", "        val = 0.0"]
    for p in range(rk.P.shape[1] - 1, -1, -1):
        out += [f"        val = (val + qd[i, {p}]) * {'x' if rk.dense_factors[p] == 0 else '(1.0 - x)'}"]
    out += ["        out[i] = y[i] + hs * val"]
    return "\n".join(out) + "\n"


def _compile(rk: RKMethod) -> dict:
    scope = {"rhs_v": rhs_v, "math": math}
    exec(generated_source(rk), scope)
    return {k: scope[k] for k in ("stages", "extra", "error", "dense", "dense_eval")}


def _compile_fixed(rk: FixedRK):
    scope = {"rhs_v": rhs_v}
    exec(generated_fixed_source(rk), scope)
    return scope["fixed_step"]


_GENERATED = {name: _compile(rk) for name, rk in RK_METHODS.items()}
_FIXED = {name: _compile_fixed(rk) for name, rk in FIXED_METHODS.items()}
_FIXED_WIDTHS = (np.int8, np.int16, np.int32, np.int64)
if len(FIXED_METHODS) > len(_FIXED_WIDTHS):  # pragma: no cover - a developer's slip
    raise RuntimeError("more fixed-step methods than marker types; add a marker scheme")

#: Compile-time marker of each fixed-step method (a signed integer whose width names it).
FIXED_MARKERS: dict[str, np.signedinteger] = {
    name: _FIXED_WIDTHS[i](0) for i, name in enumerate(FIXED_METHODS)}


def _fixed_of(mk) -> str:
    """The fixed-step method named by a marker (numba type at compile time, numpy dtype in Python)."""
    bits = mk.bitwidth if isinstance(mk, types.Integer) else np.asarray(mk).dtype.itemsize * 8
    return list(FIXED_METHODS)[[np.dtype(w).itemsize * 8 for w in _FIXED_WIDTHS].index(bits)]


def fixed_step(mk, v, t, hs, y, ks, ytmp, P, w, m):
    """One step of the fixed-step method of marker ``mk`` from ``y`` (updated in place).

    Parameters
    ----------
    mk : numpy.signedinteger
        The method's marker (:data:`FIXED_MARKERS`).
    v : numpy.integer
        The right-hand side's variant marker (:data:`~microbeam.integrate.kernel_rhs.VARIANTS`).
    t, hs : float
        Start time of the step and the step size (nondimensional).
    y : numpy.ndarray
        ``(m,)`` state, replaced by the state at ``t + hs``.
    ks, ytmp : numpy.ndarray
        Scratch: ``(n_stages, m)`` stage derivatives and ``(m,)`` stage inputs.
    P : tuple
        The packed system (:class:`~microbeam.integrate.system_pack.KernelSystem`).
    w : numpy.ndarray
        Work array of the right-hand side.
    m : int
        Number of states.

    Returns
    -------
    float
        The torque of the first stage (at ``t, y``).
    """
    return _FIXED[_fixed_of(mk)](mk, v, t, hs, y, ks, ytmp, P, w, m)


def _method_of(mk) -> str:
    """The method named by a marker: its numba type (compile time) or its numpy dtype (Python)."""
    if isinstance(mk, types.Integer) and not mk.signed:
        bits = mk.bitwidth
    elif isinstance(mk, np.unsignedinteger):
        bits = mk.dtype.itemsize * 8
    else:  # pragma: no cover - a developer's slip
        raise TypeError(f"a method marker is an unsigned integer of METHOD_MARKERS, not {mk!r}")
    return list(RK_METHODS)[[np.dtype(w).itemsize * 8 for w in _WIDTHS].index(bits)]


def rk_stages(mk, v, t, hs, y, ks, ytmp, ynew, P, w, m):
    """The stages of a step of the method of marker ``mk``; returns the torque of the last one.

    Compiled, the method is chosen by the marker's type; called from Python (the CUDA
    simulator), by its dtype. Everything is dimensionless.

    Parameters
    ----------
    mk : numpy.unsignedinteger
        The method's marker (:data:`METHOD_MARKERS`).
    v : numpy.integer
        The right-hand side's variant marker (:data:`~microbeam.integrate.kernel_rhs.VARIANTS`,
        signed; its width selects the variant).
    t, hs : float
        Start time of the step and the step size.
    y : numpy.ndarray
        ``(m,)`` state at ``t``.
    ks : numpy.ndarray
        ``(n_dense_stages, m)`` stage derivatives; row 0 (``f(t, y)``) is read, rows
        ``1 .. n_stages`` are written.
    ytmp, ynew : numpy.ndarray
        ``(m,)`` work array of the stage inputs and the new state ``y(t + hs)`` (written).
    P : tuple
        The packed closed-loop system (:mod:`microbeam.integrate.system_pack`).
    w : numpy.ndarray
        Work array of the right-hand side.
    m : int
        Number of states.

    Returns
    -------
    float
        The control torque of the last (FSAL) stage.
    """
    return _GENERATED[_method_of(mk)]["stages"](mk, v, t, hs, y, ks, ytmp, ynew, P, w, m)


def rk_extra(mk, v, t, hs, y, ks, ytmp, P, w, m):
    """The extra dense-output stages of the method of marker ``mk`` (none for DOPRI5).

    Parameters
    ----------
    mk : numpy.unsignedinteger
        The method's marker (:data:`METHOD_MARKERS`).
    v, t, hs, y, P, w, m : see rk_stages
        As in :func:`rk_stages`.
    ks : numpy.ndarray
        Stage derivatives; rows ``n_stages + 1 ..`` are written.
    ytmp : numpy.ndarray
        ``(m,)`` work array of the stage inputs.

    Returns
    -------
    float
        The torque of the last extra stage (0.0 when there is none).
    """
    return _GENERATED[_method_of(mk)]["extra"](mk, v, t, hs, y, ks, ytmp, P, w, m)


def rk_error(mk, ks, y, ynew, hs, atol, rtol, m):
    """``(err, finite)``: the error norm of a step of the method of marker ``mk``, finiteness of y_new.

    Parameters
    ----------
    mk : numpy.unsignedinteger
        The method's marker (:data:`METHOD_MARKERS`).
    ks : numpy.ndarray
        The step's stage derivatives.
    y, ynew : numpy.ndarray
        ``(m,)`` states at the start and the end of the step.
    hs : float
        The step size.
    atol, rtol : float
        Absolute and relative tolerances (nondimensional).
    m : int
        Number of states.

    Returns
    -------
    tuple of (float, bool)
        The scaled RMS error norm (accept when <= 1) and whether ``ynew`` and ``f(ynew)`` are finite.
    """
    return _GENERATED[_method_of(mk)]["error"](mk, ks, y, ynew, hs, atol, rtol, m)


def rk_dense(mk, ks, qd, m):
    """``qd = K^T P`` (continuous extension) of the method of marker ``mk``.

    Parameters
    ----------
    mk : numpy.unsignedinteger
        The method's marker (:data:`METHOD_MARKERS`).
    ks : numpy.ndarray
        The step's stage derivatives, extra stages included.
    qd : numpy.ndarray
        ``(m, n_dense)`` coefficients of the continuous extension (written).
    m : int
        Number of states.
    """
    return _GENERATED[_method_of(mk)]["dense"](mk, ks, qd, m)


def rk_dense_eval(mk, qd, y, hs, x, out, m):
    """The continuous extension at ``t + x hs`` into ``out`` (``qd`` from :func:`rk_dense`).

    Parameters
    ----------
    mk : numpy.unsignedinteger
        The method's marker (:data:`METHOD_MARKERS`).
    qd : numpy.ndarray
        ``(m, n_dense)`` coefficients from :func:`rk_dense`.
    y : numpy.ndarray
        ``(m,)`` state at the start of the step.
    hs : float
        The step size.
    x : float
        Fraction of the step, in [0, 1].
    out : numpy.ndarray
        ``(m,)`` interpolated state (written).
    m : int
        Number of states.
    """
    return _GENERATED[_method_of(mk)]["dense_eval"](mk, qd, y, hs, x, out, m)


# the overloads return the generated functions themselves (same signatures): a call in compiled
# code is a direct call of the method's code, which LLVM inlines


@overload(fixed_step)
def _fixed_step(mk, v, t, hs, y, ks, ytmp, P, w, m):  # pragma: no cover - compiled
    return _FIXED[_fixed_of(mk)]


@overload(rk_stages)
def _rk_stages(mk, v, t, hs, y, ks, ytmp, ynew, P, w, m):  # pragma: no cover - compiled
    return _GENERATED[_method_of(mk)]["stages"]


@overload(rk_extra)
def _rk_extra(mk, v, t, hs, y, ks, ytmp, P, w, m):  # pragma: no cover - compiled
    return _GENERATED[_method_of(mk)]["extra"]


@overload(rk_error)
def _rk_error(mk, ks, y, ynew, hs, atol, rtol, m):  # pragma: no cover - compiled
    return _GENERATED[_method_of(mk)]["error"]


@overload(rk_dense)
def _rk_dense(mk, ks, qd, m):  # pragma: no cover - compiled
    return _GENERATED[_method_of(mk)]["dense"]


@overload(rk_dense_eval)
def _rk_dense_eval(mk, qd, y, hs, x, out, m):  # pragma: no cover - compiled
    return _GENERATED[_method_of(mk)]["dense_eval"]
