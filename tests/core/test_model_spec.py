"""ModelSpec: the enumerated model choices, validated once, and the thin adapter of the loose form."""

from __future__ import annotations

import json

import numpy as np
import pytest

from microbeam.errors import ConfigError, ParameterError
from microbeam.model.assembly import HubBeamModel
from microbeam.model.params import TABLE1
from microbeam.model.plant import Plant
from microbeam.model.scenario import Scenario, scenario_from_dict
from microbeam.model.spec import Clamp, Kinetics, ModelSpec, Nonlinearity, Theory, as_model_spec
from microbeam.prescribed import PRESCRIBED_DEFAULTS


def test_fields_are_enums_that_read_as_their_names():
    spec = ModelSpec(3, "classical", kinetics="full", nonlinearity="inextensible", clamp="natural")
    assert spec.theory is Theory.CLASSICAL and spec.kinetics is Kinetics.FULL
    assert spec.nonlinearity is Nonlinearity.INEXTENSIBLE and spec.clamp is Clamp.NATURAL
    assert spec.kinetics == "full" and f"{spec.theory}" == "classical"
    assert json.loads(json.dumps(spec.to_dict())) == {"n_modes": 3, "theory": "classical", "kinetics": "full",
                                                      "nonlinearity": "inextensible", "clamp": "natural"}
    assert ModelSpec() == ModelSpec(1, "paper", "paper", "stretching", "natural")
    assert not spec.constant_mass and ModelSpec().constant_mass
    with pytest.raises(AttributeError):
        spec.n_modes = 2  # type: ignore[misc]


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"theory": "euler"}, "Unknown theory 'euler'; valid theories are paper, classical, couple-stress, "
                          "strain-gradient."),
    ({"kinetics": "exact"}, "Unknown kinetics 'exact'; valid kinetics are paper, conventional, full."),
    ({"nonlinearity": "soft"}, "Unknown nonlinearity 'soft'; valid nonlinearities are stretching, "
                               "inextensible, linear."),
    ({"clamp": "hinged"}, "Unknown clamp 'hinged'; valid clamps are natural, kong."),
    ({"clamp": ""}, "Unknown clamp ''; valid clamps are natural, kong."),
    ({"kinetics": 2}, "kinetics 2 is not a name but of type int"),
    ({"n_modes": 0}, "n_modes = 0 must be a positive integer"),
    ({"n_modes": 2.5}, "n_modes = 2.5 must be a positive integer"),
])
def test_bad_values_are_refused_at_construction_in_one_line(kwargs, message):
    with pytest.raises(ParameterError) as info:
        ModelSpec(**kwargs)
    assert message in str(info.value) and "\n" not in str(info.value)


def test_parse_names_where_the_value_was_written():
    with pytest.raises(ParameterError, match=r"^Unknown kinetics 'fast'; valid kinetics"):
        Kinetics.parse("fast", "--kinetics")
    with pytest.raises(ParameterError, match=r"^plant\.kinetics = 'fast' is unknown; valid kinetics"):
        Kinetics.parse("fast", "plant.kinetics")
    assert Kinetics.parse(Kinetics.FULL) is Kinetics.FULL and Theory.names()[0] == "paper"


def test_replace_validates_and_refuses_unknown_fields():
    spec = ModelSpec(2)
    assert spec.replace(kinetics="full").kinetics is Kinetics.FULL and spec.with_modes(2) is spec
    with pytest.raises(ParameterError, match="Unknown kinetics 'fast'"):
        spec.replace(kinetics="fast")
    with pytest.raises(ParameterError, match=r"Unknown ModelSpec field\(s\) \['modes'\]"):
        spec.replace(modes=3)


def test_loose_form_is_the_same_model_through_the_one_adapter():
    spec = ModelSpec(2, "couple-stress", kinetics="full", nonlinearity="inextensible")
    assert as_model_spec(2, "couple-stress", kinetics="full", nonlinearity="inextensible") == spec
    assert as_model_spec(spec) is spec and as_model_spec() == ModelSpec()
    assert as_model_spec(spec, kinetics="paper") == spec.replace(kinetics="paper")
    device = TABLE1.replace(length_scale=1e-6)
    loose = HubBeamModel.from_device(device, 2, "couple-stress", kinetics="full", nonlinearity="inextensible")
    typed = HubBeamModel.from_device(device, spec)
    assert loose.spec == typed.spec
    np.testing.assert_array_equal(loose.stiffness, typed.stiffness)
    np.testing.assert_array_equal(loose.quartic, typed.quartic)
    assert Plant.from_device(device, n_modes=2, theory="couple-stress").spec == ModelSpec(2, "couple-stress")
    with pytest.raises(ParameterError, match="number of modes is given twice"):
        as_model_spec(2, n_modes=3)
    with pytest.raises(ParameterError, match="spec must be a microbeam ModelSpec"):
        HubBeamModel.from_device(TABLE1, "paper")  # type: ignore[arg-type]


def test_model_reads_its_choices_from_its_spec():
    m = HubBeamModel.from_device(TABLE1, ModelSpec(2, kinetics="conventional"))
    assert (m.n_modes, m.theory, m.kinetics, m.nonlinearity, m.clamp) == (2, "paper", "conventional",
                                                                          "stretching", "natural")
    assert m.rebuild(n_modes=3).spec == m.spec.replace(n_modes=3)
    assert m.summary()["kinetics"] == "conventional" and type(m.summary()["kinetics"]) is str


def test_precedence_flag_over_file_over_default_is_one_function():
    sc = scenario_from_dict({"model": {"modes": 3, "kinetics": "conventional"}})
    assert sc.kinetics is Kinetics.CONVENTIONAL
    assert sc.model_spec() == ModelSpec(3, kinetics="conventional")
    assert sc.model_spec(n_modes=2, kinetics="full") == ModelSpec(2, kinetics="full")
    assert sc.model_spec(PRESCRIBED_DEFAULTS) == ModelSpec(3, kinetics="conventional",
                                                           nonlinearity="inextensible")
    assert Scenario(device=TABLE1).model_spec(PRESCRIBED_DEFAULTS) == PRESCRIBED_DEFAULTS
    with pytest.raises(ParameterError, match=r"^Unknown kinetics 'fast'; valid kinetics"):
        sc.model_spec(kinetics="fast")
    with pytest.raises(ConfigError, match=r"<dict>: model\.clamp = 'hinged' is unknown; valid clamps"):
        scenario_from_dict({"model": {"clamp": "hinged"}})
