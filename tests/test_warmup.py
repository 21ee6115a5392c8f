"""``microbeam warm-up`` and the notice before a long compilation (issue 22 item 1)."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from microbeam.errors import ParameterError
from microbeam.integrate.rk_codegen import generated_fixed_source
from microbeam.integrate.rk_methods import RK4
from microbeam.warmup import ENGINE_FORMS, warm_up


def test_rk4_is_a_tableau_of_order_four():
    b, c, a = RK4.B, RK4.C[:-1], RK4.A[:4, :4]
    assert np.allclose(a.sum(axis=1), c, rtol=0, atol=1e-15) and RK4.C[-1] == 1.0
    for k, rhs in ((0, 1.0), (1, 0.5), (2, 1.0 / 3.0), (3, 0.25)):
        assert b @ c**k == pytest.approx(rhs, rel=1e-15, abs=0)  # bushy-tree order conditions
    assert b @ a @ c == pytest.approx(1.0 / 6.0, rel=1e-15, abs=0)
    assert b @ a @ a @ c == pytest.approx(1.0 / 24.0, rel=1e-15, abs=0)
    src = generated_fixed_source(RK4)
    assert src.count("rhs_v(") == 4 and "y[i] = y[i] + hs * acc" in src


def test_every_engine_and_plant_form_is_named_and_unknown_ones_are_refused():
    assert len(ENGINE_FORMS) == 18 and "hybrid-rk4/general" in ENGINE_FORMS
    with pytest.raises(ParameterError, match="engine form 'scalar/x' is unknown"):
        warm_up(("scalar/x",))


def test_warm_up_command_reports_each_form(run_json):
    d = run_json("warm-up", "--form", "fixed-rk4/one-mode", "--form", "fixed-rk4/n-mode")
    assert set(d["cpu_s"]) == {"fixed-rk4/one-mode", "fixed-rk4/n-mode"} and min(d["cpu_s"].values()) > 0


@pytest.mark.slow
def test_a_first_compilation_is_announced_once_and_a_cached_run_is_silent(tmp_path):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    cmd = [sys.executable, "-m", "microbeam", "warm-up", "--form", "fixed-rk4/one-mode", "--json"]
    first = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600, check=False)
    assert first.returncode == 0, first.stderr
    assert first.stderr.count("microbeam: compiling the fixed-step engine") == 1
    assert first.stderr.count("\n") == 1 and "microbeam warm-up" in first.stderr
    again = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600, check=False)
    assert again.returncode == 0 and again.stderr == ""
