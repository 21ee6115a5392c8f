"""Sweep specs: parsing, sampling, the spec hash and every validation message."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from microbeam.control import DEFAULT_GAINS
from microbeam.errors import ConfigError
from microbeam.model.params import TABLE1
from microbeam.sweep.spec.reader import (
    DIMENSION_ORDER,
    load_spec,
    spec_from_canonical,
    spec_from_dict,
    spec_from_toml,
)

GRID = """
[sweep]
design = "grid"
chunk_size = 7

[plant]
modes = 2
theory = "classical"

[horizon]
t_end = "0.5 ms"

[solver]
rtol = 1e-9
settling_band = "2e-4 rad"
coarse_points = 11

[gains]
abar2 = { values = [1.5, 1.9136, 2.2] }
epsbar = { min = 0.5, max = 2.0, num = 4 }
omegabar = { min = 0.05, max = 0.5, num = 2, scale = "log" }

[device]
target = "both"
length = { min = -0.1, max = 0.1, num = 5, target = "plant" }
youngs_modulus = { value = 0.02 }

[initial]
q_f0 = { values = ["1e-7 m", "0.2 um"] }
q_theta0 = "1 mrad"
"""

RANDOM = """
[sweep]
design = "random"
samples = 1000
seed = 42
chunk_size = 128

[horizon]
periods = 8

[gains]
abar2 = { min = 1.0, max = 2.5 }
omegabar = { min = 0.01, max = 1.0, scale = "log" }
abar3 = { values = [0.5, 1.0, 2.0] }

[initial]
q_f0 = { min = "-2e-7 m", max = "2e-7 m" }
"""


def test_grid_spec_parses_units_defaults_and_sizes() -> None:
    s = spec_from_toml(GRID)
    assert s.design == "grid" and s.n_modes == 2 and s.theory == "classical"
    assert s.t_end == pytest.approx(5e-4) and s.periods is None
    assert s.rtol == 1e-9 and s.atol == 1e-10  # atol default
    assert s.settling_band == pytest.approx(2e-4)
    # 3 abar2 x 4 epsbar x 2 omegabar x 5 length x 2 q_f0
    assert s.n_samples == 3 * 4 * 2 * 5 * 2
    assert s.n_chunks == math.ceil(s.n_samples / 7)
    assert s.chunk_bounds(s.n_chunks - 1) == (7 * (s.n_chunks - 1), s.n_samples)
    assert [d.name for d in s.dimensions] == [
        n for n in DIMENSION_ORDER if n in {d.name for d in s.dimensions}
    ]
    assert s.dimension("abar1").values == (DEFAULT_GAINS.abar[0],)
    assert s.dimension("d_length").target == "plant"
    assert s.dimension("d_youngs_modulus").target == "both"
    assert s.dimension("q_f0").values == pytest.approx((1e-7, 2e-7))
    assert s.dimension("q_theta0").values == pytest.approx((1e-3,))
    np.testing.assert_allclose(s.dimension("omegabar").grid_values(), [0.05, 0.5])


def test_grid_inputs_are_the_cartesian_product_in_c_order() -> None:
    s = spec_from_toml(GRID)
    inp = s.inputs()
    assert set(inp) == {d.name for d in s.dimensions}
    rows = {tuple(inp[d.name][i] for d in s.varied) for i in range(s.n_samples)}
    assert len(rows) == s.n_samples  # every combination exactly once
    assert np.all(inp["q_f0"][:2] == [1e-7, 2e-7])  # the last dimension varies fastest
    assert np.all(inp["abar2"][: s.n_samples // 3] == 1.5)
    np.testing.assert_array_equal(s.inputs(17, 40)["epsbar"], inp["epsbar"][17:40])


def test_random_inputs_are_reproducible_and_blockwise() -> None:
    s = spec_from_toml(RANDOM)
    a = s.inputs()
    assert s.n_samples == 1000 and s.seed == 42
    for lo, hi in [(0, 1), (5, 133), (999, 1000), (128, 256)]:
        b = s.inputs(lo, hi)
        for k in a:
            np.testing.assert_array_equal(b[k], a[k][lo:hi])
    assert np.all((a["abar2"] >= 1.0) & (a["abar2"] < 2.5))
    assert np.all((a["omegabar"] >= 0.01) & (a["omegabar"] <= 1.0))
    assert np.median(a["omegabar"]) == pytest.approx(0.1, rel=0.2)  # log-uniform median
    assert set(np.unique(a["abar3"])) == {0.5, 1.0, 2.0}
    assert np.all(a["abar1"] == DEFAULT_GAINS.abar[0])
    other = spec_from_toml(RANDOM.replace("seed = 42", "seed = 43")).inputs(0, 10)
    assert not np.array_equal(other["abar2"], a["abar2"][:10])


def test_hash_identifies_the_content_not_the_wording() -> None:
    s = spec_from_toml(GRID)
    reworded = (
        GRID.replace('"0.5 ms"', "5e-4")
        .replace('"2e-4 rad"', '"0.2 mrad"')
        .replace('q_theta0 = "1 mrad"', "q_theta0 = 0.001")
    )
    assert spec_from_toml("# a comment\n" + reworded).hash == s.hash
    assert spec_from_toml(GRID.replace("rtol = 1e-9", "rtol = 1e-10")).hash != s.hash
    assert spec_from_toml(GRID.replace("chunk_size = 7", "chunk_size = 8")).hash != s.hash
    assert spec_from_toml(GRID.replace("num = 4", "num = 5")).hash != s.hash
    assert spec_from_toml(GRID.replace('target = "plant"', 'target = "both"')).hash != s.hash
    assert len(s.hash) == 64


def test_canonical_round_trip_keeps_the_hash() -> None:
    for text in (GRID, RANDOM):
        s = spec_from_toml(text)
        r = spec_from_canonical(s.to_dict() | {}, text=text)
        import json

        r2 = spec_from_canonical(json.loads(s.canonical_json()))
        assert r.hash == r2.hash == s.hash
        assert [d.name for d in r2.dimensions] == [d.name for d in s.dimensions]
        for k, v in s.inputs(0, 20).items():
            np.testing.assert_array_equal(r2.inputs(0, 20)[k], v)


def test_defaults_and_nominal_device(tmp_path) -> None:
    s = spec_from_toml("[horizon]\nperiods = 1\n")
    assert s.n_samples == 1 and s.nominal == TABLE1 and s.chunk_size == 1000
    assert s.dimension("q_f0").values == (1e-7,)
    p = tmp_path / "s.toml"
    p.write_text('[nominal]\nlength = "450 um"\n[horizon]\nperiods = 1\n[device]\nlength = -0.1\n')
    s2 = load_spec(p)
    assert s2.nominal.length == pytest.approx(450e-6) and s2.source == str(p)
    assert s2.dimension("d_length").values == (-0.1,)


def _err(text: str) -> str:
    with pytest.raises(ConfigError) as info:
        spec_from_toml(text, source="s.toml")
    msg = str(info.value)
    assert msg.startswith("s.toml: ") and "\n" not in msg
    return msg


H = "[horizon]\nperiods = 1\n"

ERRORS = [
    # (spec text, fragments the message must contain)
    ("[sweeps]\n" + H, ["unknown section [sweeps]", "valid sections"]),
    ("[sweep]\nchunksize = 3\n" + H, ["unknown key sweep.chunksize = 3", "valid keys"]),
    ("[sweep]\ndesign = 'latin'\n" + H, ["sweep.design = 'latin'", '"grid" or "random"']),
    ("[sweep]\nsamples = 10\n" + H, ["sweep.samples = 10", 'design = "random"']),
    ("[sweep]\ndesign = 'random'\nseed = 1\n" + H, ["sweep.samples is missing"]),
    ("[sweep]\ndesign = 'random'\nsamples = 3\n" + H, ["sweep.seed is missing"]),
    ("[sweep]\ndesign = 'random'\nsamples = 0\nseed = 1\n" + H, ["sweep.samples = 0", "outside [1,"]),
    ("[sweep]\ndesign = 'random'\nsamples = 2\nseed = -1\n" + H, ["sweep.seed = -1"]),
    ("[sweep]\nchunk_size = 0\n" + H, ["sweep.chunk_size = 0", "outside [1,"]),
    ("[sweep]\nchunk_size = 2.5\n" + H, ["sweep.chunk_size = 2.5", "must be an integer"]),
    ("[sweep]\nchunk_size = true\n" + H, ["sweep.chunk_size = True", "must be an integer"]),
    ("[plant]\nmodes = 0\n" + H, ["plant.modes = 0"]),
    ("[plant]\nkinetics = 'exact'\n" + H, ["plant.kinetics = 'exact' is unknown", "valid kinetics are"]),
    ("[plant]\ntheory = 'magic'\n" + H, ["plant.theory = 'magic' is unknown", "valid theories"]),
    ("", ["[horizon] must give exactly one of t_end", "found none"]),
    ("[horizon]\nperiods = 1\nt_end = 1e-3\n", ["exactly one of", "['t_end', 'periods']"]),
    ("[horizon]\nt_end = '1 m'\n", ["horizon.t_end = '1 m'", "dimension"]),
    ("[horizon]\nt_end = -1e-3\n", ["horizon.t_end = -0.001 must be > 0"]),
    ("[horizon]\nperiods = 0\n", ["horizon.periods = 0.0 must be > 0"]),
    ("[horizon]\nperiods = 'nan'\n", ["horizon.periods = 'nan' is a str", "a number"]),
    ("[solver]\nrtol = 1.0\n" + H, ["[solver]: rtol = 1.0 is outside [1e-14, 1e-1]"]),
    ("[solver]\natol = 0\n" + H, ["[solver]: atol = 0.0 must be finite and > 0"]),
    ("[solver]\nsettling_band = '1 s'\n" + H, ["solver.settling_band = '1 s'", "dimension"]),
    ("[solver]\nsettling_band = 0\n" + H, ["solver.settling_band = 0 must be > 0"]),
    ("[solver]\ncoarse_points = 1\n" + H, ["solver.coarse_points = 1 is not allowed"]),
    ("[solver]\ncoarse_points = -3\n" + H, ["solver.coarse_points = -3"]),
    ("[solver]\nmax_steps = 0\n" + H, ["solver.max_steps = 0"]),
    ("[solver]\nbound = -1\n" + H, ["[solver]: bound = -1.0 must be > 0"]),
    ("[solver]\nrtol = inf\n" + H, ["solver.rtol = inf is not finite"]),
    ("[gains]\nabar4 = 1\n" + H, ["unknown key gains.abar4 = 1"]),
    ("[gains]\nomegabar = -0.1\n" + H, ["gains.omegabar = -0.1 must be >= 0", "eq. (14)"]),
    ("[gains]\nomegabar = {min = -0.1, max = 1, num = 2}\n" + H, ["gains.omegabar.min = -0.1 must be >= 0"]),
    ("[gains]\nabar2 = 'big'\n" + H, ["gains.abar2 = 'big' is a str", "give a number"]),
    ("[gains]\nabar2 = {min = 1, max = 2}\n" + H, ["gains.abar2", "has no 'num'", "num = <points >= 2>"]),
    ("[gains]\nabar2 = {min = 1, max = 2, num = 1}\n" + H, ["gains.abar2.num = 1"]),
    (
        "[gains]\nabar2 = {min = 2, max = 1, num = 3}\n" + H,
        ["gains.abar2.min = 2.0 must be < gains.abar2.max"],
    ),
    ("[gains]\nabar2 = {min = 1, num = 3}\n" + H, ["gains.abar2", "without max"]),
    ("[gains]\nabar2 = {values = []}\n" + H, ["gains.abar2.values = []", "non-empty list"]),
    ("[gains]\nabar2 = {values = [1, 'x']}\n" + H, ["gains.abar2.values[1] = 'x'"]),
    ("[gains]\nabar2 = {value = 1, values = [1, 2]}\n" + H, ["exactly one of 'value', 'values'"]),
    ("[gains]\nabar2 = {values = [1, 2], num = 3}\n" + H, ["gains.abar2.num = 3 only applies", "range"]),
    ("[gains]\nabar2 = {step = 1}\n" + H, ["unknown key gains.abar2.step = 1"]),
    (
        "[gains]\nabar2 = {min = 0, max = 2, num = 3, scale = 'log'}\n" + H,
        ["gains.abar2.min = 0.0 must be > 0"],
    ),
    ("[gains]\nabar2 = {min = 1, max = 2, num = 3, scale = 'cubic'}\n" + H, ["gains.abar2.scale = 'cubic'"]),
    (
        "[sweep]\ndesign = 'random'\nsamples = 2\nseed = 0\n[gains]\nabar2 = {min = 1, max = 2, num = 3}\n"
        + H,
        ["gains.abar2.num = 3 is not used by a random sweep"],
    ),
    ("[device]\nlenght = 0.1\n" + H, ["unknown key device.lenght = 0.1", "length"]),
    ("[device]\nlength = -1.0\n" + H, ["device.length = -1.0", "must be > -1"]),
    ("[device]\nlength = {min = -1.5, max = 0, num = 2}\n" + H, ["device.length.min = -1.5", "> -1"]),
    ("[device]\ntarget = 'design'\n" + H, ["device.target = 'design'", '"plant"', '"both"']),
    ("[device]\nlength = {value = 0.1, target = 'model'}\n" + H, ["device.length.target = 'model'"]),
    (
        "[device]\nlength_scale = 0.1\n" + H,
        ["device.length_scale: the nominal length_scale is 0", "[nominal]"],
    ),
    ("[initial]\nq_f0 = '1 kg'\n" + H, ["initial.q_f0 = '1 kg'", "dimension"]),
    ("[initial]\nq_theta0 = {values = ['1 rad', '2 s']}\n" + H, ["initial.q_theta0.values[1] = '2 s'"]),
    ("[initial]\nq_f1 = 0\n" + H, ["unknown key initial.q_f1 = 0"]),
    ("[nominal]\nlength = '5 kg'\n" + H, ["nominal.length = '5 kg'"]),
    ("[nominal]\nwidht = 1\n" + H, ["nominal.widht", "valid keys"]),
    ("gains = 3\n" + H, ["[gains] must be a table"]),
    ("[horizon\nperiods = 1\n", ["not valid TOML"]),
]


@pytest.mark.parametrize(("text", "fragments"), ERRORS, ids=[f"e{i:02d}" for i in range(len(ERRORS))])
def test_invalid_specs_are_refused_with_a_message(text: str, fragments: list[str]) -> None:
    msg = _err(text)
    for frag in fragments:
        assert frag in msg, f"{frag!r} not in {msg!r}"


def test_missing_file_and_bad_data(tmp_path) -> None:
    with pytest.raises(ConfigError, match="does not exist"):
        load_spec(tmp_path / "nope.toml")
    with pytest.raises(ConfigError, match="must be a table of sections"):
        spec_from_dict([1, 2])  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="not a chunk of this sweep"):
        spec_from_toml(H).chunk_bounds(1)
    with pytest.raises(ConfigError, match="not a canonical"):
        spec_from_canonical({"format": "other"})


def test_huge_grid_is_refused() -> None:
    big = "[gains]\n" + "".join(
        f"{g} = {{min = 1, max = 2, num = 1000}}\n" for g in ("abar1", "abar2", "abar3", "epsbar")
    )
    assert "more than" in _err(big + H)


def test_plant_table_is_the_model_spec_and_keeps_old_hashes() -> None:
    """``[plant]`` names the scenario's keys (``modes``, ``theory``, ``kinetics``, ...); the old
    ``n_modes`` is read with a DeprecationWarning, and a spec without the new keys hashes as before."""
    s = spec_from_toml(GRID)
    with pytest.warns(DeprecationWarning, match=r"plant\.n_modes is the old name of plant\.modes"):
        old = spec_from_toml(GRID.replace("modes = 2", "n_modes = 2"))
    assert old.hash == s.hash and old.plant_spec == s.plant_spec
    assert "kinetics" not in s.to_dict()["plant"]
    full = spec_from_toml(GRID.replace("modes = 2", 'modes = 2\nkinetics = "full"'))
    assert full.hash != s.hash and full.plant_spec.kinetics == "full" and full.design_spec.kinetics == "paper"
    again = spec_from_canonical(json.loads(full.canonical_json()))
    assert again.hash == full.hash and again.plant_spec == full.plant_spec
    with pytest.raises(ConfigError, match=r"plant\.modes and plant\.n_modes both give"):
        spec_from_toml(GRID.replace("modes = 2", "modes = 2\nn_modes = 2"))


def test_gains_file_gives_the_gains_and_table_keys_override_it(tmp_path) -> None:
    (tmp_path / "g.json").write_text(json.dumps({"abar": [1.1, 1.8, 0.9], "epsbar": 0.7, "omegabar": 0.25}),
                                     encoding="utf-8")
    path = tmp_path / "s.toml"
    path.write_text('[horizon]\nperiods = 1\n[gains]\nfile = "g.json"\nomegabar = { values = [0.1, 0.2] }\n',
                    encoding="utf-8")
    s = load_spec(path)
    inp = s.inputs()
    assert s.n_samples == 2 and list(inp["abar2"]) == [1.8, 1.8] and list(inp["epsbar"]) == [0.7, 0.7]
    assert list(inp["omegabar"]) == [0.1, 0.2]
    (tmp_path / "g.json").write_text(json.dumps({"abar": [1.1, 1.8, 0.9], "epsbar": 0.8, "omegabar": 0.25}),
                                     encoding="utf-8")
    assert load_spec(path).hash != s.hash  # the file's values are part of the spec
    with pytest.raises(ConfigError, match=r"gains\.file = 'missing\.json': Gains file .* does not exist"):
        spec_from_toml('[horizon]\nperiods = 1\n[gains]\nfile = "missing.json"\n', base_dir=tmp_path)
    with pytest.raises(ConfigError, match=r"gains\.file = 3 must be the path of a JSON gains file"):
        spec_from_toml("[horizon]\nperiods = 1\n[gains]\nfile = 3\n")
