"""One set of solver options, one Status vocabulary, methods by name.

(:mod:`microbeam.integrate.options`, :mod:`~microbeam.integrate.status`, :mod:`~microbeam.integrate.methods`)
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from microbeam.errors import ParameterError
from microbeam.integrate import (
    DEFAULT_OPTIONS,
    METHOD_NAMES,
    METHODS,
    PIController,
    PolySystem,
    SolverOptions,
    Status,
    integrate_dopri5,
    run_method,
)


def damped_system() -> PolySystem:
    """A damped nonlinear two-coordinate loop (cubic stiffness on the first coordinate)."""
    C = np.zeros((2, 2, 2, 2))
    C[0, 0, 0, 0] = 0.3
    return PolySystem(
        Minv=np.array([[1.2, -0.4], [-0.4, 0.9]]), K=np.diag([1.0, 0.0]), C=C, b=np.array([0.2, 1.0]),
        kq=np.array([-0.5, -1.0]), kv=np.array([-0.1, -0.4]), qref=np.array([0.0, 0.5]),
        cm=np.array([1.0, 0.0]), kc=0.05, tau0=0.0,
    )


Y0 = np.array([0.3, -0.2, 0.1, 0.4])


# ------------------------------------------------------------------------------------------------
# SolverOptions
# ------------------------------------------------------------------------------------------------
def test_one_set_of_defaults():
    assert SolverOptions() == DEFAULT_OPTIONS
    # DOP853: fewer evaluations than DOPRI5 at these tolerances (docs/benchmarks.md, "Default method")
    assert (DEFAULT_OPTIONS.method, DEFAULT_OPTIONS.rtol, DEFAULT_OPTIONS.atol) == ("dop853", 1e-8, 1e-10)
    assert DEFAULT_OPTIONS.max_steps == 1_000_000
    assert DEFAULT_OPTIONS.bound == 1e3  # 0.1.0 had 1e6 in the engines and sweeps, 1e3 in simulate
    assert DEFAULT_OPTIONS.controller is None  # the method's own controller
    assert SolverOptions(method="dopri5").step_controller == PIController()  # Hairer's DOPRI5 constants
    assert SolverOptions(method="dop853").step_controller == PIController(alpha=0.125, beta=0.0,
                                                                         reject_exponent=0.125)
    assert DEFAULT_OPTIONS.replace(method="dop853").step_controller.alpha == 0.125
    assert METHOD_NAMES == tuple(METHODS) == ("dopri5", "dop853", "scipy-DOP853", "scipy-RK45", "scipy-Radau",
                                               "scipy-LSODA")
    with pytest.raises(dataclasses.FrozenInstanceError):
        DEFAULT_OPTIONS.rtol = 1e-3  # type: ignore[misc]
    d = DEFAULT_OPTIONS.to_dict()
    assert d["bound"] == 1e3 and d["max_steps"] == 1_000_000 and isinstance(d["controller"], dict)


def test_replace_and_resolve():
    o = SolverOptions(rtol=1e-6)
    assert o.replace(atol=None) is o  # None keeps the value
    assert o.replace(atol=1e-9) == SolverOptions(rtol=1e-6, atol=1e-9)
    assert SolverOptions.resolve(None, rtol=None) is DEFAULT_OPTIONS
    assert SolverOptions.resolve(o, bound=5.0) == SolverOptions(rtol=1e-6, bound=5.0)
    assert SolverOptions(max_steps=np.int64(7)).max_steps == 7
    assert isinstance(SolverOptions(max_steps=np.int64(7)).max_steps, int)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"method": "euler"}, r"Unknown method 'euler'; valid methods are dopri5, dop853, scipy-DOP853"),
        ({"rtol": 0.5}, r"rtol = 0.5 is outside \[1e-14, 1e-1\]; pass a relative tolerance"),
        ({"rtol": True}, r"rtol = True is a boolean; pass a number"),
        ({"atol": "small"}, r"atol = 'small' is not a number; pass a float"),
        ({"atol": 0.0}, r"atol = 0.0 must be finite and > 0"),
        ({"max_steps": 1.5}, r"max_steps = 1.5 must be an integer >= 1"),
        ({"bound": 0.0}, r"bound = 0.0 must be > 0 \(it caps max \|y_i\|"),
        ({"controller": 0.9}, r"controller = 0.9 must be a PIController"),
    ],
)
def test_solver_options_refuse_bad_values(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        SolverOptions(**kwargs)


def test_unknown_option_and_options_of_the_wrong_type():
    with pytest.raises(ParameterError, match=r"Unknown solver option\(s\) \['tol'\]; valid options are"):
        DEFAULT_OPTIONS.replace(tol=1e-3)
    with pytest.raises(ParameterError, match="options must be a SolverOptions, got dict"):
        SolverOptions.resolve({"rtol": 1e-3})  # type: ignore[arg-type]


def test_options_and_keyword_overrides_are_the_same_integration():
    sys = damped_system()
    a = integrate_dopri5(sys, Y0, 20.0, options=SolverOptions(rtol=1e-6, atol=1e-9))
    b = integrate_dopri5(sys, Y0, 20.0, rtol=1e-6, atol=1e-9)
    # a keyword override wins over the options
    c = integrate_dopri5(sys, Y0, 20.0, options=SolverOptions(rtol=1e-3, atol=1e-9), rtol=1e-6)
    for r in (b, c):
        np.testing.assert_array_equal(r.y_final, a.y_final)
        assert (r.n_accepted, r.n_rejected) == (a.n_accepted, a.n_rejected)
    assert integrate_dopri5(sys, Y0, 20.0, rtol=1e-3).n_accepted < a.n_accepted  # the tolerance is used
    # the PI constants are options too: another controller takes other steps
    d = integrate_dopri5(sys, Y0, 20.0, options=SolverOptions(rtol=1e-6, atol=1e-9,
                                                               controller=PIController(safety=0.5)))
    assert d.n_accepted > a.n_accepted


# ------------------------------------------------------------------------------------------------
# Status
# ------------------------------------------------------------------------------------------------
def test_status_codes_labels_and_outcomes():
    assert Status.labels() == {-2: "not_computed", -1: "skipped_invalid_gains", 0: "success", 1: "diverged",
                               2: "max_steps", 3: "step_underflow", 4: "nonfinite", 5: "not_converged"}
    assert [s.outcome for s in (Status.SUCCESS, Status.DIVERGED, Status.NONFINITE, Status.MAX_STEPS)] == [
        "success", "diverged", "diverged", "max_steps"]
    assert Status.NONFINITE.label == "nonfinite" and Status.NONFINITE.diverged
    assert not Status.MAX_STEPS.diverged
    np.testing.assert_array_equal(Status.diverged_mask([-2, -1, 0, 1, 2, 3, 4]),
                                  [False, False, False, True, False, False, True])
    assert Status.describe_codes().startswith("-2 not_computed, -1 skipped_invalid_gains, 0 success")


def test_status_messages_say_what_to_do():
    done = Status.SUCCESS.message(5.0, 5.0, n_accepted=12)
    assert done == "Integration reached t_end = 5 in 12 accepted steps."
    m = Status.DIVERGED.message(3.5, 10.0, bound=1e3, ymax=2e3)
    assert "exceeded bound = 1000 at s = 3.5" in m and "check the gains" in m
    assert "initial state is outside the divergence bound" in Status.DIVERGED.message(0, 1, initial=True)
    assert "maximum number of steps (9)" in Status.MAX_STEPS.message(1.0, 2.0, max_steps=9)
    assert "step size fell below 1e-14" in Status.STEP_UNDERFLOW.message(1.0, 2.0)
    assert "non-finite value" in Status.NONFINITE.message(1.0, 2.0)
    assert "violate eq. (26)" in Status.SKIPPED.message(0, 0)
    assert "resume the sweep" in Status.NOT_COMPUTED.message(0, 0)
    assert "did not approach the set point" in Status.NOT_CONVERGED.message(1.0, 1.0)


# ------------------------------------------------------------------------------------------------
# Methods by name
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("method", ["scipy-RK45", "scipy-DOP853"])
def test_scipy_runners_count_steps_and_honour_max_steps(method):
    sys = damped_system()
    s_save = np.linspace(0.0, 20.0, 11)
    opts = SolverOptions(method=method, rtol=1e-8, atol=1e-10)
    full = run_method(sys, Y0, 20.0, s_save, opts)
    assert full.status == Status.SUCCESS and full.n_valid == s_save.size
    ref = solve_ivp(sys.rhs_np, (0.0, 20.0), Y0, method=method.split("-")[1], rtol=1e-8, atol=1e-10)
    assert full.n_accepted == ref.t.size - 1  # the steps solve_ivp takes (0.1.0 reported -1)
    np.testing.assert_allclose(full.y_final, ref.y[:, -1], rtol=1e-12, atol=1e-14)
    cut = run_method(sys, Y0, 20.0, s_save, opts.replace(max_steps=5))
    assert cut.status == Status.MAX_STEPS and cut.n_accepted == 5 and cut.t_final < 20.0
    assert "maximum number of steps (5)" in cut.message
    assert 0 < cut.n_valid < s_save.size and np.all(np.isnan(cut.y_save[cut.n_valid:]))
    # the same vocabulary and the same bound test as the compiled engine
    small = run_method(sys, Y0, 20.0, s_save, opts.replace(bound=0.35))
    compiled = run_method(sys, Y0, 20.0, s_save, SolverOptions(bound=0.35))
    assert small.status == compiled.status == Status.DIVERGED
