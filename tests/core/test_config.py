"""TOML scenario files and quantities with units (:mod:`microbeam.model.scenario`)."""

from __future__ import annotations

import math

import pytest
from scipy.optimize import brentq

from microbeam.errors import ConfigError, ParameterError, UnitError
from microbeam.model.assembly import HubBeamModel
from microbeam.model.params import TABLE1, Device
from microbeam.model.scenario import Scenario, load_config, parse_quantity, scenario_from_dict
from microbeam.model.spec import ModelSpec

FULL_TOML = """
[device]
length = "0.6 mm"
width = "30 um"
thickness = "3000 nm"
youngs_modulus = "107 GPa"
density = "2.33 g/cm^3"
hub_inertia = "2.6e-5 kg*um^2"
length_scale = "0.5 um"
l0 = "1 um"
l1 = "2 um"
l2 = "3 um"
poisson_ratio = 0.3

[model]
modes = 3
theory = "couple-stress"
"""


# parse_quantity -----------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("text", "unit", "expected"),
    [
        ("500 um", "m", 500e-6),
        ("107 GPa", "Pa", 107e9),
        ("2330 kg/m^3", "kg/m^3", 2330.0),
        ("2.6e-5 kg*um^2", "kg*m^2", 2.6e-17),
        ("0.5 mm", "m", 5e-4),
        (3, "m", 3.0),
        (2.5e-6, "m", 2.5e-6),
        ("0.27", "1", 0.27),
    ],
)
def test_parse_quantity(text, unit, expected):
    assert parse_quantity(text, unit) == pytest.approx(expected, rel=1e-13)


def test_parse_wrong_dimension():
    with pytest.raises(UnitError, match=r"device\.length = '500 kg' has dimension \[mass\] but"):
        parse_quantity("500 kg", "m", key="device.length")


# "3 um +", "3 um )" and "um/0" make pint raise AssertionError, TokenError and
# ZeroDivisionError; they must still come out as UnitError.
@pytest.mark.parametrize("text", ["five um", "500 furlongz", "", "3 um +", "3 um )", "um/0"])
def test_parse_unparsable(text):
    with pytest.raises(UnitError, match=r"device\.length = .* is not a quantity pint understands"):
        parse_quantity(text, "m", key="device.length")


@pytest.mark.parametrize("text", ["3,5 um", "1,000 um"])
def test_parse_comma_refused(text):
    # pint ignores commas: "3,5 um" would silently become 35 um.
    with pytest.raises(UnitError, match="contains a comma"):
        parse_quantity(text, "m", key="device.length")


@pytest.mark.parametrize("text", ["inf um", "nan m", "1e400 m", math.inf, math.nan])
def test_parse_non_finite(text):
    with pytest.raises(UnitError, match="is not finite"):
        parse_quantity(text, "m", key="device.length")


def test_parse_boolean_and_bad_type():
    with pytest.raises(UnitError, match="is a boolean"):
        parse_quantity(True, "m")
    with pytest.raises(UnitError, match="must be a string with units or a number"):
        parse_quantity([500, "um"], "m")  # type: ignore[arg-type]


def test_unit_error_is_parameter_error():
    assert issubclass(UnitError, ParameterError)
    assert issubclass(ConfigError, ValueError)


# load_config ---------------------------------------------------------------------------------------
def test_defaults_without_file():
    sc = load_config(None)
    assert sc == Scenario(device=TABLE1)
    assert (sc.modes, sc.theory, sc.source) == (None, None, "<defaults>")


def test_full_file_round_trip(write_file):
    p = write_file(FULL_TOML)
    sc = load_config(p)
    d = sc.device
    assert d.length == pytest.approx(6e-4, rel=1e-14)
    assert d.width == pytest.approx(30e-6, rel=1e-14)
    assert d.thickness == pytest.approx(3e-6, rel=1e-14)
    assert d.youngs_modulus == pytest.approx(107e9, rel=1e-14)
    assert d.density == pytest.approx(2330.0, rel=1e-14)
    assert d.hub_inertia == pytest.approx(2.6e-17, rel=1e-14)
    assert d.length_scale == pytest.approx(0.5e-6, rel=1e-14)
    assert (d.l0, d.l1, d.l2) == pytest.approx((1e-6, 2e-6, 3e-6), rel=1e-14)
    assert d.poisson_ratio == 0.3
    assert (sc.modes, sc.theory, sc.source) == (3, "couple-stress", str(p))
    # Writing the SI values back as plain numbers gives the same device.
    si = "\n".join(f"{k} = {v!r}" for k, v in d.to_dict().items())
    again = load_config(write_file(f"[device]\n{si}\n", "si.toml"))
    assert again.device == d


def test_table1_file_equals_preset(write_file):
    text = """
    [device]
    length = "500 um"
    width = "30 um"
    thickness = "3 um"
    youngs_modulus = "107 GPa"
    density = "2330 kg/m^3"
    hub_inertia = "2.6e-5 kg*um^2"
    length_scale = "0 um"
    poisson_ratio = 0.27
    """
    d = load_config(write_file(text)).device
    for k, v in TABLE1.to_dict().items():
        assert getattr(d, k) == pytest.approx(v, rel=1e-14), k


def test_missing_keys_keep_table1(write_file):
    sc = load_config(write_file('[device]\nlength = "1 mm"\n'))
    assert sc.device == TABLE1.replace(length=1e-3)
    assert sc.modes is None and sc.theory is None
    assert load_config(write_file("", "empty.toml")).device == TABLE1


def test_wrong_dimension_in_file(write_file):
    p = write_file('[device]\nlength = "500 kg"\n')
    with pytest.raises(UnitError, match=r"device\.length = '500 kg' has dimension \[mass\]"):
        load_config(p)


def test_unparsable_quantity_in_file(write_file):
    p = write_file('[device]\nyoungs_modulus = "107 GigaPascalz"\n')
    with pytest.raises(UnitError, match=r"device\.youngs_modulus = .* is not a quantity pint understands"):
        load_config(p)


@pytest.mark.parametrize("value", ['"0 um"', '"-3 um"', "0", "-1.0"])
def test_non_positive_in_file(write_file, value):
    p = write_file(f"[device]\nthickness = {value}\n")
    with pytest.raises(UnitError, match=r"device\.thickness = .* must be positive"):
        load_config(p)


@pytest.mark.parametrize("value", ["inf", "nan", '"inf um"'])
def test_non_finite_in_file(write_file, value):
    p = write_file(f"[device]\nwidth = {value}\n")
    with pytest.raises(UnitError, match=r"device\.width = .* is not finite"):
        load_config(p)


def test_negative_length_scale_in_file(write_file):
    p = write_file('[device]\nlength_scale = "-1 um"\n')
    with pytest.raises(UnitError, match=r"length_scale = .* must be >= 0"):
        load_config(p)


def test_bad_poisson_ratio_in_file(write_file):
    p = write_file("[device]\npoisson_ratio = 0.6\n")
    with pytest.raises(UnitError, match=r"poisson_ratio = 0\.6 must lie in \(-1, 0\.5\)"):
        load_config(p)


def test_unknown_device_key(write_file):
    p = write_file('[device]\nlenght = "500 um"\n')
    with pytest.raises(ConfigError, match=r"unknown key device\.lenght = '500 um'; valid keys are length"):
        load_config(p)


def test_unknown_model_key(write_file):
    p = write_file("[model]\nmodez = 2\n")
    with pytest.raises(ConfigError, match=r"unknown key\(s\) \['model\.modez'\]"):
        load_config(p)


def test_unknown_section(write_file):
    p = write_file("[controller]\nabar1 = 1.0\n")
    with pytest.raises(ConfigError, match=r"unknown section\(s\) \['controller'\]; valid sections"):
        load_config(p)


def test_section_not_a_table():
    with pytest.raises(ConfigError, match=r"'device' must be a table"):
        scenario_from_dict({"device": 3})
    with pytest.raises(ConfigError, match=r"'model' must be a table"):
        scenario_from_dict({"model": "paper"})


def test_missing_file(tmp_path):
    with pytest.raises(ConfigError, match=r"does not exist or is not a file; check the path"):
        load_config(tmp_path / "nope.toml")
    with pytest.raises(ConfigError, match="does not exist"):
        load_config(tmp_path)  # a directory is not a config file


def test_invalid_toml(write_file):
    p = write_file('[device\nlength = "500 um"\n')
    with pytest.raises(ConfigError, match="is not valid TOML"):
        load_config(p)


def test_undecodable_file(tmp_path):
    p = tmp_path / "latin1.toml"
    p.write_bytes(b'[device]\nlength = "500 \xb5m"\n')
    with pytest.raises(ConfigError, match="cannot be read"):
        load_config(p)


@pytest.mark.parametrize("value", ["0", "-1", '"2"', "true", "1.5"])
def test_bad_model_modes(write_file, value):
    p = write_file(f"[model]\nmodes = {value}\n")
    with pytest.raises(ConfigError, match=r"model\.modes = .* must be a positive integer"):
        load_config(p)


def test_bad_model_theory(write_file):
    p = write_file('[model]\ntheory = "nonlocal"\n')
    with pytest.raises(
        ConfigError,
        match=r"model\.theory = 'nonlocal' is unknown; valid theories are paper, classical, "
        r"couple-stress, strain-gradient",
    ):
        load_config(p)


def _beta1_sigma1() -> tuple[float, float]:
    """First root of 1 + cos x cosh x = 0 and its mode's sigma = (cosh b + cos b) / (sinh b + sin b)."""
    b = brentq(lambda x: 1.0 + math.cos(x) * math.cosh(x), 1.5, 2.5, xtol=1e-15, rtol=1e-15)
    return b, (math.cosh(b) + math.cos(b)) / (math.sinh(b) + math.sin(b))


#: int_0^1 phi_1" phi_1"" dxi of the first clamped-free mode (docs/model.md; exact in core/test_model.py)
D2D4_11 = 10.609919490


@pytest.mark.parametrize("theory", ["paper", "classical", "couple-stress", "strain-gradient"])
def test_every_theory_accepted(theory):
    """The scenario's theory and length scales reach the model: K_11 is that theory's closed form."""
    sc = scenario_from_dict({
        "device": {"length_scale": "1.5 um", "l0": "0.5 um", "l1": "1 um", "l2": "2 um",
                   "poisson_ratio": 0.3},
        "model": {"theory": theory, "modes": 2},
    })
    assert (sc.theory, sc.modes, sc.source) == (theory, 2, "<dict>")
    assert isinstance(sc.device, Device)
    d = sc.device
    assert (d.length_scale, d.l0, d.l1, d.l2) == pytest.approx((1.5e-6, 0.5e-6, 1e-6, 2e-6), rel=1e-14)
    assert d.poisson_ratio == 0.3
    m = HubBeamModel.from_device(d, ModelSpec(sc.modes, sc.theory))
    assert m.theory == theory and m.n_modes == 2 and m.stiffness.shape == (2, 2)
    b, sigma = _beta1_sigma1()
    L, h, nu = d.length, d.thickness, d.poisson_ratio
    ei = d.youngs_modulus * d.second_moment
    mu_a, mu_i = d.shear_modulus * d.area, d.shear_modulus * d.second_moment
    classical = ei * b**4 / L**3  # EI (beta_1 L)^4 / L^3
    l, l0, l1, l2 = 1.5e-6, 0.5e-6, 1e-6, 2e-6
    # int phi'''^2 = -phi''(0) phi'''(0) - int phi'' phi'''' with phi''(0) = 2 b^2, phi'''(0) = -2 sigma b^3
    d3d3 = 4 * sigma * b**5 - D2D4_11
    expected = {
        "classical": classical,
        # eq. (1): EI int w''^2 + EI l^2 int w'' w''''
        "paper": classical * (1 + (l / L) ** 2 * D2D4_11 / b**4),
        # modified couple stress: EI -> EI + mu A l^2, i.e. the ratio 1 + 6 (l/h)^2 / (1 + nu)
        "couple-stress": classical * (1 + 6 * (l / h) ** 2 / (1 + nu)),
        # strain gradient (Lam et al.): c22 = EI + mu A (2 l0^2 + 8/15 l1^2 + l2^2),
        # c33 = mu I (2 l0^2 + 4/5 l1^2)
        "strain-gradient": (ei + mu_a * (2 * l0**2 + 8 / 15 * l1**2 + l2**2)) * b**4 / L**3
        + mu_i * (2 * l0**2 + 4 / 5 * l1**2) * d3d3 / L**5,
    }[theory]
    assert m.stiffness[0, 0] == pytest.approx(expected, rel=1e-9)
    if theory != "classical":  # the length scales change K_11 by far more than the tolerance
        assert abs(expected / classical - 1) > 1e-6
