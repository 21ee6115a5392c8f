"""Device parameters, Table 1 preset and validation (:mod:`microbeam.model.params`)."""

from __future__ import annotations

import dataclasses
import math

import pytest

from microbeam.errors import MicrobeamError, ParameterError
from microbeam.model.params import PARAMETER_NAMES, TABLE1, Device

POSITIVE_FIELDS = ("length", "width", "thickness", "youngs_modulus", "density", "hub_inertia")
LENGTH_SCALES = ("length_scale", "l0", "l1", "l2")


def test_table1_values_in_si():
    assert TABLE1.length == 500e-6
    assert TABLE1.width == 30e-6
    assert TABLE1.thickness == 3e-6
    assert TABLE1.youngs_modulus == 107e9
    assert TABLE1.density == 2330.0
    assert TABLE1.hub_inertia == pytest.approx(2.6e-5 * 1e-12, rel=1e-15)  # kg um^2 -> kg m^2
    assert TABLE1.length_scale == 0.0
    assert (TABLE1.l0, TABLE1.l1, TABLE1.l2) == (0.0, 0.0, 0.0)
    assert TABLE1.poisson_ratio == 0.27
    assert Device() == TABLE1


def test_derived_properties():
    d = TABLE1
    assert d.area == pytest.approx(90e-12, rel=1e-14)
    assert d.second_moment == pytest.approx(30e-6 * (3e-6) ** 3 / 12, rel=1e-14)
    assert d.shear_modulus == pytest.approx(107e9 / 2.54, rel=1e-14)
    assert d.mass_per_length == pytest.approx(2330 * 90e-12, rel=1e-14)
    assert d.beam_mass == pytest.approx(2330 * 90e-12 * 500e-6, rel=1e-14)
    assert d.hub_inertia_ratio == pytest.approx(2.6e-17 / (2330 * 90e-12 * (500e-6) ** 3), rel=1e-14)
    assert d.hub_inertia_ratio == pytest.approx(0.99189318, rel=1e-7)
    scale = math.sqrt(107e9 * d.second_moment / (2330 * 90e-12 * (500e-6) ** 4))
    assert d.clamped_frequency_scale == pytest.approx(scale, rel=1e-14)
    # rectangular section: sqrt(EI / (rho A L^4)) = h / L^2 sqrt(E / (12 rho)); f_1 ~ 13.14 kHz
    assert d.clamped_frequency_scale == pytest.approx(3e-6 / (500e-6) ** 2 * math.sqrt(107e9 / (12 * 2330)))
    assert 1.87510407**2 * scale / (2 * math.pi) == pytest.approx(13.136e3, rel=1e-4)


def test_integers_become_floats_and_device_is_frozen():
    d = Device(density=2330)
    assert isinstance(d.density, float)
    with pytest.raises(dataclasses.FrozenInstanceError):
        d.length = 1.0  # type: ignore[misc]


def test_to_dict_and_units_cover_every_field():
    names = [f.name for f in dataclasses.fields(Device)]
    assert list(TABLE1.to_dict()) == names
    assert set(Device.units()) == set(names)
    assert Device(**TABLE1.to_dict()) == TABLE1
    assert Device.units()["hub_inertia"] == "kg*m^2"


def test_errors_are_value_errors():
    assert issubclass(ParameterError, ValueError)
    assert issubclass(ParameterError, MicrobeamError)


# Validation: one test per rule -------------------------------------------------------------------
@pytest.mark.parametrize("bad", ["500 um", None, True, 1 + 2j])
def test_not_a_real_number(bad):
    with pytest.raises(ParameterError, match=r"Device\.length = .* is not a real number"):
        Device(length=bad)


@pytest.mark.parametrize("name", [*POSITIVE_FIELDS, "length_scale", "poisson_ratio"])
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite(name, bad):
    with pytest.raises(ParameterError, match=rf"Device\.{name} = .* is not finite"):
        Device(**{name: bad})


@pytest.mark.parametrize("name", POSITIVE_FIELDS)
@pytest.mark.parametrize("bad", [0.0, -1e-6])
def test_non_positive(name, bad):
    with pytest.raises(ParameterError, match=rf"Device\.{name} = .* must be positive"):
        Device(**{name: bad})


@pytest.mark.parametrize("name", LENGTH_SCALES)
def test_negative_length_scale(name):
    with pytest.raises(ParameterError, match=rf"Device\.{name} = .* must be >= 0"):
        Device(**{name: -1e-9})
    assert getattr(Device(**{name: 0.0}), name) == 0.0  # zero is allowed


@pytest.mark.parametrize("bad", [-1.0, 0.5, 0.7, -3.0])
def test_bad_poisson_ratio(bad):
    with pytest.raises(ParameterError, match=r"poisson_ratio = .* must lie in \(-1, 0\.5\)"):
        Device(poisson_ratio=bad)


@pytest.mark.parametrize("good", [-0.99, 0.0, 0.49])
def test_good_poisson_ratio(good):
    assert Device(poisson_ratio=good).poisson_ratio == good


def test_replace_unknown_field():
    with pytest.raises(ParameterError, match=r"Unknown device field\(s\) \['colour'\]"):
        TABLE1.replace(colour=1.0)


def test_replace_changes_and_revalidates():
    d = TABLE1.replace(length=1e-3, length_scale=1e-6)
    assert (d.length, d.length_scale) == (1e-3, 1e-6)
    assert TABLE1.length == 500e-6  # original untouched
    with pytest.raises(ParameterError, match="must be positive"):
        TABLE1.replace(width=0.0)


def test_perturbed_unknown_name():
    with pytest.raises(ParameterError, match=r"Unknown parameter 'poisson_ratio'; valid names are"):
        TABLE1.perturbed("poisson_ratio", 0.1)


@pytest.mark.parametrize("bad", [-1.0, -1.5, math.nan, math.inf])
def test_perturbed_bad_delta(bad):
    with pytest.raises(ParameterError, match=r"delta = .* must be finite and > -1"):
        TABLE1.perturbed("length", bad)


@pytest.mark.parametrize("name", PARAMETER_NAMES)
def test_perturbed_scales_one_parameter(name):
    base = TABLE1.replace(length_scale=1e-6, l0=1e-6, l1=2e-6, l2=3e-6, damping_ratio=1e-3)
    p = base.perturbed(name, -0.07)
    assert getattr(p, name) == pytest.approx(getattr(base, name) * 0.93, rel=1e-15)
    others = {k: v for k, v in p.to_dict().items() if k != name}
    assert others == {k: v for k, v in base.to_dict().items() if k != name}
