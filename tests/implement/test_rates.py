"""Minimum stable sample rate, delay margin and the stability map of the default design."""

from __future__ import annotations

import numpy as np
import pytest

from microbeam.errors import ParameterError
from microbeam.implement import (
    Implementation,
    delay_margin,
    digital_loop,
    linear_loop,
    min_sample_rate,
    rate_map,
)
from microbeam.implement.rates import spectral_radii
from microbeam.io import write_netcdf_atomic


@pytest.mark.parametrize(("delay", "f_star"), [(0, 317.03e3), (1, 967.53e3)])
def test_minimum_rate_of_the_default_design(model, ctrl, delay, f_star):
    res = min_sample_rate(model, ctrl, Implementation(1e6, delay_samples=delay))
    assert res.rate_hz == pytest.approx(f_star, rel=2e-4, abs=0)
    assert res.verified and res.reason == ""
    assert res.rate_hz == pytest.approx(res.predicted_hz, rel=0.02, abs=0)  # (D + 1/2) / tau*
    lo, hi = res.bracket_hz
    assert lo < res.rate_hz < hi and hi / lo < 1.011  # one step of the 1 % grid
    below, above = spectral_radii(model, ctrl, res.impl, [res.rate_hz * 0.999, res.rate_hz * 1.001])
    assert below > 1.0 > above
    assert res.to_dict()["min_sample_rate_hz"] == res.rate_hz


def test_delay_margin_of_the_default_design(model, ctrl):
    dm = delay_margin(linear_loop(model, ctrl))
    assert dm.delay_s == pytest.approx(1.5471e-6, rel=1e-4, abs=0)
    assert dm.phase_margin_deg == pytest.approx(10.086, abs=1e-3)
    assert dm.crossover_rad_s == pytest.approx(113782, rel=1e-4, abs=0)


@pytest.mark.parametrize("delay", [0.5, 2.0])
def test_minimum_rate_is_the_delay_margin_with_half_a_sample_for_the_hold(model, ctrl, delay):
    res = min_sample_rate(model, ctrl, Implementation(1e6, delay_samples=delay))
    assert res.rate_hz == pytest.approx(res.predicted_hz, rel=0.02, abs=0)


def test_delay_in_seconds_is_kept_as_the_rate_changes(model, ctrl):
    res = min_sample_rate(model, ctrl, Implementation(1e6, delay_seconds=5e-7))
    assert res.rate_hz == pytest.approx(res.predicted_hz, rel=0.02, abs=0)
    assert res.impl.delay == pytest.approx(5e-7 * res.rate_hz)
    assert digital_loop(model, ctrl, res.impl).spectral_radius == pytest.approx(1.0, abs=1e-9)


def test_a_delay_beyond_the_margin_has_no_stable_rate(model, ctrl):
    res = min_sample_rate(model, ctrl, Implementation(1e6, delay_seconds=2e-6))
    assert res.rate_hz is None and "delay margin" in res.reason


def test_observer_loop_radii_are_those_of_its_digital_loop(model, ctrl, kalman_2mhz):
    rates = [1.2e6, 3e6]
    got = spectral_radii(model, ctrl, kalman_2mhz, rates)
    want = [digital_loop(model, ctrl, kalman_2mhz.with_rate(f)).spectral_radius for f in rates]
    assert np.allclose(got, want, rtol=0, atol=1e-15)


def test_rate_map_dataset(model, ctrl, tmp_path):
    rates = np.geomspace(2e5, 4e6, 6)
    ds = rate_map(model, ctrl, Implementation(1e6), rates, [0.0, 1.0], delay_unit="samples")
    for name, var in {**ds.data_vars, **ds.coords}.items():
        assert "units" in var.attrs and "long_name" in var.attrs, name
    assert ds.spectral_radius.shape == (6, 2)
    assert np.array_equal(ds.stable.values, ds.spectral_radius.values < 1)
    assert ds.min_sample_rate.values == pytest.approx([317.03e3, 967.53e3], rel=2e-4, abs=0)
    col = ds.spectral_radius.sel(delay=1.0).values
    assert np.allclose(
        col, spectral_radii(model, ctrl, Implementation(1e6, delay_samples=1), rates), atol=1e-14
    )
    path = tmp_path / "map.nc"
    write_netcdf_atomic(ds, path)
    assert path.exists() and ds.attrs["delay_margin_s"] == pytest.approx(1.5471e-6, rel=1e-4, abs=0)


def test_rate_map_refuses_bad_grids(model, ctrl):
    impl = Implementation(1e6)
    with pytest.raises(ParameterError, match="delay_unit = 'ms' must be 's' or 'samples'"):
        rate_map(model, ctrl, impl, [1e6], [0.0], delay_unit="ms")
    with pytest.raises(
        ParameterError, match=r"rates = \[0.0\] must be a non-empty list of finite numbers > 0 Hz"
    ):
        rate_map(model, ctrl, impl, [0.0], [0.0])
    with pytest.raises(ParameterError, match=r"delays = \[-1.0\] must be a non-empty list"):
        rate_map(model, ctrl, impl, [1e6], [-1.0])
    with pytest.raises(ParameterError, match="rates must be finite and > 0 Hz"):
        spectral_radii(model, ctrl, impl, [-1.0])


def test_any_plant_and_controller(model, ctrl):
    """An undamped 3-mode plant is limited by its top mode (f* ~ 2 f_3); the PD and LQR baselines sample."""
    from microbeam.control import design_lqr, design_pd
    from microbeam.model.plant import Plant

    assert min_sample_rate(Plant.from_model(model, 3), ctrl, Implementation(1e6)).rate_hz == pytest.approx(
        476.10e3, rel=2e-4, abs=0
    )
    for other in (design_lqr(model), design_pd(model, 1.0, 0.2)):
        res = min_sample_rate(model, other, Implementation(1e6))
        assert res.verified and res.rate_hz < 317e3
        assert digital_loop(model, other, Implementation(2e6, delay_samples=1)).stable
