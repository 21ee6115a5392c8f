"""A sweep spec is a scenario plus its dimensions (issue 19, item 1): ``[model]``, the nominal device as
``[device]`` quantities, ``[sweep] scenario = "file.toml"``, and the older spellings beside them."""

from __future__ import annotations

import json
import subprocess
import sys
import warnings

import numpy as np
import pytest

from microbeam.errors import ConfigError
from microbeam.model.params import TABLE1
from microbeam.model.scenario import load_config
from microbeam.model.spec import ModelSpec
from microbeam.sweep import evaluate as ev
from microbeam.sweep.runner import run_sweep
from microbeam.sweep.spec.reader import load_spec, spec_from_toml

REST = """
[horizon]
periods = 3
[gains]
omegabar = { values = [0.2, 0.3] }
[device]
target = "both"
width = { values = [-0.05, 0.05] }
youngs_modulus = 0.02
[initial]
q_f0 = "1e-7 m"
"""
#: The older spelling: [plant] with n_modes, the nominal device in [nominal].
OLD = ('[sweep]\nchunk_size = 3\n[plant]\nn_modes = 2\ntheory = "classical"\nnonlinearity = "inextensible"\n'
       '[nominal]\nlength = "450 um"\nthickness = "3.2 um"\ndamping_ratio = 1e-3\n' + REST)
_MODEL = '[model]\nmodes = 2\ntheory = "classical"\nnonlinearity = "inextensible"\n'
#: The one schema: the scenario's [model] keys, the nominal device as quantities under [device].
_NOMINAL = '[device]\nlength = "450 um"\nthickness = "3.2 um"\nquality_factor = 500\n'
NEW = "[sweep]\nchunk_size = 3\n" + _MODEL + REST.replace("[device]\n", _NOMINAL)
#: A scenario file serving `simulate --config` and, by [sweep] scenario, the sweep.
SCENARIO = _NOMINAL + _MODEL


def test_old_and_new_spellings_resolve_to_the_same_spec_and_results(tmp_path) -> None:
    """[plant]/[nominal], [model]/[device] quantities and [sweep] scenario = give one resolved spec (the
    same canonical form and hash), the same samples and the same results; a store written with the old
    spelling resumes with the new one."""
    with pytest.warns(DeprecationWarning, match=r"plant\.n_modes is the old name"):
        old = spec_from_toml(OLD)
    new = spec_from_toml(NEW)
    (tmp_path / "device.toml").write_text(SCENARIO, encoding="utf-8")
    via_file = tmp_path / "sweep.toml"
    via_file.write_text('[sweep]\nchunk_size = 3\nscenario = "device.toml"\n' + REST, encoding="utf-8")
    scen = load_spec(via_file)
    assert load_config(tmp_path / "device.toml").device == scen.nominal  # the scenario reader's device
    mixed = spec_from_toml("[sweep]\nchunk_size = 3\n" + _MODEL + '[nominal]\nlength = "450 um"\n'
                           + REST.replace("[device]\n", _NOMINAL.replace('length = "450 um"\n', "")))
    assert old.nominal.damping_ratio == new.nominal.damping_ratio == 1e-3
    for spec in (new, scen, mixed):
        assert spec.to_dict() == old.to_dict() and spec.hash == old.hash
        assert spec.plant_spec == old.plant_spec == ModelSpec(2, "classical", nonlinearity="inextensible")
        for k, v in old.inputs().items():
            np.testing.assert_array_equal(spec.inputs()[k], v)
    a, b = ev.evaluate_chunk(old, 0).outputs, ev.evaluate_chunk(new, 0).outputs
    assert a.keys() == b.keys()
    for name in a:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    store = tmp_path / "s.zarr"
    run_sweep(old, store, workers=1, progress=False)
    assert run_sweep(scen, store, resume=True, workers=1, progress=False).complete


def test_scenario_file_is_the_base_and_the_spec_overrides_it_key_by_key(tmp_path) -> None:
    (tmp_path / "device.toml").write_text(SCENARIO, encoding="utf-8")
    text = ('[sweep]\nscenario = "device.toml"\n[model]\nmodes = 3\n[horizon]\nperiods = 1\n'
            '[device]\nthickness = "3.5 um"\ndamping_ratio = "2e-3"\n')
    spec = spec_from_toml(text, base_dir=tmp_path)
    assert spec.plant_spec == ModelSpec(3, "classical", nonlinearity="inextensible")  # modes overridden
    assert spec.nominal.length == pytest.approx(450e-6) and spec.nominal.thickness == pytest.approx(3.5e-6)
    assert spec.nominal.damping_ratio == pytest.approx(2e-3)  # replaces the file's quality_factor
    plain = spec_from_toml('[model]\nkinetics = "full"\n[horizon]\nperiods = 1\n')
    assert plain.plant_spec == ModelSpec(1, kinetics="full") and plain.nominal == TABLE1


def _err(text: str, tmp_path=None) -> str:
    with pytest.raises(ConfigError) as info:
        spec_from_toml(text, source="s.toml", base_dir=tmp_path)
    msg = str(info.value)
    assert msg.startswith("s.toml: ") and "\n" not in msg
    return msg


H = "[horizon]\nperiods = 1\n"


@pytest.mark.parametrize(("text", "fragments"), [
    ("[model]\nmodes = 2\n[plant]\nmodes = 2\n" + H, ["[model] and [plant] both give the plant", "older"]),
    ('[nominal]\nlength = "450 um"\n[device]\nlength = "460 um"\n' + H,
     ["device.length = '460 um' and nominal.length = '450 um' both give the nominal length"]),
    ("[sweep]\nscenario = 3\n" + H, ["sweep.scenario = 3 must be the path of a scenario TOML file"]),
    ('[sweep]\nscenario = "none.toml"\n' + H,
     ["sweep.scenario = 'none.toml': Scenario file", "does not exist"]),
    ("[model]\nmodes = 21\n" + H, ["model.modes = 21 is outside [1, 20]"]),
    ("[model]\nmodes = 0\n" + H, ["model.modes = 0 must be a positive integer"]),
    ("[model]\nkinetics = 'exact'\n" + H, ["model.kinetics = 'exact' is unknown"]),
    ("[model]\nn_modes = 2\n" + H, ["unknown key(s) ['model.n_modes']"]),
    ('[device]\nlength = "5 kg"\n' + H, ["device.length = '5 kg' has dimension"]),
    ("[device]\nquality_factor = { values = [100, 200] }\n" + H, ["device.quality_factor"]),
    ("nominal = 3\n" + H, ["[nominal] must be a table, got 3"]),
    ("model = 3\n" + H, ["[model] must be a table, got 3"]),
    ("[device]\ndamping_ratio = 0.1\n" + H, ["nominal damping_ratio is 0", 'damping_ratio = "1e-3"']),
])
def test_new_messages_name_the_key(text: str, fragments: list[str], tmp_path) -> None:
    msg = _err(text, tmp_path)
    for frag in fragments:
        assert frag in msg, f"{frag!r} not in {msg!r}"


def test_an_invalid_scenario_file_is_refused_naming_the_file(tmp_path) -> None:
    (tmp_path / "bad.toml").write_text("[gains]\nabar2 = 1\n", encoding="utf-8")
    msg = _err('[sweep]\nscenario = "bad.toml"\n' + H, tmp_path)
    assert "sweep.scenario = 'bad.toml'" in msg and "unknown section(s) ['gains']" in msg


def _microbeam(args, cwd):
    return subprocess.run([sys.executable, "-m", "microbeam", *map(str, args)], capture_output=True,
                          text=True, cwd=cwd, timeout=600, check=False)


@pytest.mark.slow
def test_tune_gains_out_feeds_a_full_kinetics_sweep_inline_and_through_a_scenario(tmp_path, repo_root):
    """``tune --gains-out g.json``, then a sweep with ``[model] kinetics = "full"`` and ``[gains] file``,
    and the same sweep through ``[sweep] scenario = `` (the file `simulate --config` reads): both run,
    carry the tuned gains and give the same store."""
    proc = _microbeam(["tune", "--uncertainty", "length=-0.1:0.1", "--seed", "3", "--maxiter", "2",
                       "--restarts", "1", "--no-proof", "--json", "--gains-out", tmp_path / "g.json"],
                      repo_root)
    assert proc.returncode == 0, proc.stderr
    tuned = json.loads(proc.stdout)["gains"]
    rest = ('[horizon]\nt_end = "0.05 ms"\n[gains]\nfile = "g.json"\n'
            '[initial]\nq_f0 = { values = ["1e-7 m", "2e-7 m"] }\n')
    model = '[model]\nmodes = 2\nkinetics = "full"\nnonlinearity = "inextensible"\n'
    (tmp_path / "inline.toml").write_text(model + '[device]\nhub_radius = "20 um"\n' + rest, encoding="utf-8")
    (tmp_path / "plant.toml").write_text('[device]\nhub_radius = "20 um"\n' + model, encoding="utf-8")
    (tmp_path / "via.toml").write_text('[sweep]\nscenario = "plant.toml"\n' + rest, encoding="utf-8")
    sim = _microbeam(["simulate", "--config", "plant.toml", "--t-end", "1e-5", "--json"], tmp_path)
    assert sim.returncode == 0, sim.stderr
    import xarray as xr

    stores = []
    for name in ("inline", "via"):
        run = _microbeam(["sweep", f"{name}.toml", "--store", f"{name}.zarr", "--workers", "1", "--json",
                          "--no-progress"], tmp_path)
        assert run.returncode == 0, run.stderr
        assert json.loads(run.stdout)["status_counts"] == {"success": 2}
        stores.append(xr.open_zarr(tmp_path / f"{name}.zarr"))
    assert stores[0].attrs["spec_hash"] == stores[1].attrs["spec_hash"]
    assert json.loads(stores[0].attrs["spec_json"])["plant"]["kinetics"] == "full"
    for i in range(3):
        assert np.all(stores[0][f"abar{i + 1}"].values == tuned["abar"][i])
    np.testing.assert_array_equal(stores[0]["x_final"].values, stores[1]["x_final"].values)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for ds in stores:
            ds.close()


def test_the_example_sweep_takes_its_device_from_the_example_scenario(repo_root) -> None:
    """examples/aluminium_link_sweep.toml: the scenario file is the base, the spec's [model] overrides it."""
    spec = load_spec(repo_root / "examples" / "aluminium_link_sweep.toml")
    assert spec.nominal == load_config(repo_root / "examples" / "aluminium_link.toml").device
    assert spec.plant_spec == ModelSpec(2) and spec.n_samples == 6
    out = ev.evaluate_chunk(spec, 0).outputs
    assert np.all(out["valid_gains"])
