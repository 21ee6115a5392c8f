"""Hostile and extreme inputs of issue 24, each a real ``microbeam`` process: one line, exit 2,
before any work (no traceback, no hang, nothing silently wrong), and no more than about 200
characters of the input echoed back."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

CLI = [sys.executable, "-c", "import sys; from microbeam.cli import main; sys.exit(main())"]

SWEEP = """
[sweep]
design = "random"
samples = {samples}
seed = 1
chunk_size = {chunk}
[horizon]
periods = 2
[gains]
abar2 = {{ min = 1.5, max = 2.2 }}
"""


def _files(d: Path) -> None:
    (d / "w.toml").write_text('[device]\nwidth = "1e-320 m"\n')
    (d / "len.toml").write_text('[device]\nlength = "1e-30 m"\n')
    (d / "thick.toml").write_text('[device]\nthickness = "1 m"\n')
    (d / "deep.toml").write_text("x = " + "[" * 50_000 + "]" * 50_000 + "\n")
    (d / "bignum.toml").write_text("[device]\nlength = " + "1" * 5_000_000 + "\n")
    (d / "bigq.toml").write_text('[device]\nlength = "' + "1" * 5_000_000 + ' m"\n')
    (d / "deep.json").write_text("[" * 100_000 + "]" * 100_000)
    (d / "g111.json").write_text(json.dumps({"abar": "111", "epsbar": 1.0, "omegabar": 0.1}))
    (d / "spec.toml").write_text(SWEEP.format(samples=20, chunk=10))
    (d / "huge.toml").write_text(SWEEP.format(samples=10**10, chunk=10**5))
    (d / "deepspec.toml").write_text("x = " + "[" * 50_000 + "]" * 50_000 + "\n")
    values = ", ".join(f"{1.5 + i * 1e-7:.7f}" for i in range(400_004))
    (d / "many.toml").write_text(SWEEP.format(samples=1, chunk=4).replace(
        'design = "random"\nsamples = 1\nseed = 1', 'design = "grid"').replace(
        "{ min = 1.5, max = 2.2 }", f"{{ values = [{values}] }}"))


CASES = [
    ("width 1e-320 m (was LinAlgError)", ["model", "--config", "w.toml"],
     "w.toml: device.width = 9.99989e-321 m is below 1e-10 m (an atom)"),
    ("length 1e-30 m (was omega_1 = 2e58 rad/s)", ["model", "--config", "len.toml"],
     "len.toml: device.length = 1e-30 m is below 1e-10 m (an atom)"),
    ("thickness 1 m on a 500 um beam", ["model", "--config", "thick.toml"],
     "device.thickness = 1 m is not smaller than device.length = 0.0005 m, so the device is not a beam"),
    ("TOML nested 50,000 deep (was RecursionError)", ["model", "--config", "deep.toml"],
     "Config file 'deep.toml' nests arrays or tables too deeply to be read"),
    ("a 5 MB integer in TOML", ["model", "--config", "bignum.toml"],
     "Config file 'bignum.toml' holds a number that cannot be read"),
    ("a 5 MB quantity in TOML (was a hang)", ["model", "--config", "bigq.toml"],
     "device.length = '11111111111111111111'... is 5000002 characters long, not a quantity"),
    ("gains JSON nested 100,000 deep (was RecursionError)", ["design", "--gains-file", "deep.json"],
     "Gains file 'deep.json' is nested too deeply to be a gains file"),
    ('gains "abar": "111" (was read as (1, 1, 1))', ["design", "--gains-file", "g111.json"],
     "Gains file 'g111.json': 'abar' = '111' must be a list of three numbers"),
    ("--hub-rate 1e308 (was OverflowError)", ["model", "--hub-rate", "1e308"],
     "--hub-rate 1e+308 rad/s moves the beam tip at 5e+304 m/s, at or above the speed of sound"),
    ("--hub-rate 1e12 (tip faster than light)", ["model", "--hub-rate", "1e12", "--kinetics", "full"],
     "--hub-rate 1e+12 rad/s moves the beam tip at 5e+08 m/s"),
    ("--length-scale 1e308 (was OverflowError)", ["model", "--length-scale", "1e308"],
     "length_scale = 1e+308 m is beyond 100 times the beam length"),
    ("design --si --a 0 0 0 (was ZeroDivisionError)", ["design", "--si", "--a", "0", "0", "0"],
     "for which a1 a3 - a2^2 = 0 (or a1 = a2 = 0): the shaped inertia of eq. (10) is singular"),
    ("--noise adc=inf (was OverflowError)", ["implement", "--fs", "2e6", "--noise", "adc=inf"],
     "noise spec item 'adc=inf': 'inf' is not finite"),
    ("--noise adc=nan (was ValueError)", ["implement", "--fs", "2e6", "--noise", "adc=nan"],
     "noise spec item 'adc=nan': 'nan' is not finite"),
    ("--noise adc=-5 (was 'no ADC')", ["implement", "--fs", "2e6", "--noise", "adc=-5"],
     "noise spec item 'adc=-5': bits must be a whole number >= 0"),
    ("--nonlinearity '' (was stretching)", ["model", "--nonlinearity", ""],
     "Unknown nonlinearity ''; valid nonlinearities are stretching, inextensible, linear."),
    ("reproduce --out '' (wrote into the current directory)", ["reproduce", "--out", ""],
     "--out '' is empty; give a path (an empty path would mean the current directory)"),
    ("sweep --store ''", ["sweep", "spec.toml", "--store="],
     "--store '' is empty; give a path"),
    ("--cluster local:100000", ["sweep", "spec.toml", "--store", "x.zarr", "--cluster", "local:100000"],
     "--cluster local:100000 asks for more worker processes than this machine can hold"),
    ("a 1e10-sample sweep (no size estimate before)", ["sweep", "huge.toml", "--store", "h.zarr"],
     "the store of 10000000000 samples would take up to"),
    ("400,004 values with chunk_size 4 (100,001 chunks)", ["sweep", "many.toml", "--store", "m.zarr"],
     "the sweep has 100001 chunks of sweep.chunk_size = 4 samples, more than the limit of 100000; raise "
     "sweep.chunk_size to at least 5."),
    ("sweep spec nested 50,000 deep", ["sweep", "deepspec.toml", "--store", "d.zarr"],
     "deepspec.toml nests arrays or tables too deeply to be read"),
    ("a 1e8 x 1e8 stability map (was ArrayMemoryError)",
     ["map", "--x", "1.5", "1.95", "100000000", "--y", "0.8", "1.2", "100000000"],
     "the stability map (100000000 x 100000000 gains) would need about"),
    ("1e12 Monte Carlo samples (was ArrayMemoryError)",
     ["montecarlo", "--param", "length=normal:0:0.01", "--samples", "1000000000000"],
     "the Monte Carlo run (1000000000000 samples) would need about"),
    ("a 1e9 x 1e9 rate map (was a hang)",
     ["implement", "--map", "--fs", "1e5", "1e7", "1000000000", "--delay", "0", "1e-6", "1000000000"],
     "the rate map (1000000000 x 1000000000 points) would need about"),
]


@pytest.fixture(scope="module")
def workdir(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("hostile")
    _files(d)
    return d


@pytest.mark.parametrize(("case", "argv", "fragment"), CASES, ids=[c[0] for c in CASES])
def test_hostile_input_is_refused_in_one_line(workdir, case, argv, fragment) -> None:
    r = subprocess.run([*CLI, *argv], capture_output=True, text=True, cwd=workdir, timeout=300)
    assert r.returncode == 2, (case, r.returncode, r.stderr[-2000:])
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("microbeam: error: "), r.stderr[-2000:]
    assert fragment in lines[0], lines[0]
    assert len(lines[0]) < 400, "the message echoes too much input"
    assert not list(workdir.glob("*.zarr")), "a refused sweep left a store"


def test_hub_rate_with_paper_kinetics_says_it_has_no_effect(workdir) -> None:
    r = subprocess.run([*CLI, "model", "--hub-rate", "3e4", "--json"], capture_output=True, text=True,
                       cwd=workdir, timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stderr.strip() == (
        "microbeam: note: --hub-rate has no effect with kinetics 'paper' (eq. 2 has no centrifugal "
        "stiffening, so the frequencies do not depend on the hub rate); use --kinetics conventional or "
        "full to see them change.")
    assert json.loads(r.stdout)["hub_rate_rad_s"] == 3e4
    full = subprocess.run([*CLI, "model", "--hub-rate", "3e4", "--kinetics", "full", "--json"],
                          capture_output=True, text=True, cwd=workdir, timeout=300)
    assert full.returncode == 0 and full.stderr == "", full.stderr
