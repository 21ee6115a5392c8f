"""Run the bad inputs of docs/cli.md through the CLI and print their table (case, command, exit, message).

Every case runs in-process (``microbeam.cli.main``) in a temporary working directory prepared with
the files the cases name (``spec.toml``, a store ``s.zarr``, a file ``afile``, a directory ``adir``,
...), so the messages show relative paths. ``tests/cli/test_cli_error_table.py`` checks that the
table in docs/cli.md is what this script prints. The Ctrl-C rows come from real processes
(``tests/sweep/test_sweep_interrupt.py``) and are listed separately in the docs.

Usage::

    python scripts/cli_error_table.py            # print the markdown table
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import shutil
import sys
import tempfile
from pathlib import Path

SPEC = """
[sweep]
design = "grid"
chunk_size = 4

[horizon]
periods = 2

[gains]
abar2 = { values = [1.9136, 9.0] }

[initial]
q_f0 = { values = ["1e-7 m", "2e-7 m", "3e-7 m", "4e-7 m", "5e-7 m"] }
"""

#: Cases whose message depends on the machine (the number of Numba threads): compare the exit only.
MACHINE_DEPENDENT = {"sweep --workers 0"}

#: (case, argv). ``RO`` is replaced by a directory in which no file can be created (and back in the
#: message, so that the table reads the same for every user).
CASES: list[tuple[str, list[str]]] = [
    # --- the failures of issue 10 -------------------------------------------------------------
    ("read-only directory (simulate --out)", ["simulate", "--out", "RO/r.nc"]),
    ("read-only directory (reproduce --out)", ["reproduce", "--out", "RO/x"]),
    ("read-only directory (sweep --store)", ["sweep", "spec.toml", "--store", "RO/r.zarr"]),
    ("--out names a directory", ["simulate", "--out", "adir"]),
    ("reproduce --out names a file", ["reproduce", "--out", "afile"]),
    ("unknown plot suffix (nothing written)", ["simulate", "--out", "r.nc", "--plot", "r.xyz"]),
    ("missing parent directory of --plot (created)", ["robustness", "--param", "length", "--grid", "21",
                                                      "--plot", "new/dir/r.png"]),
    ("mode count 60", ["model", "--modes", "60"]),
    ("mode count 1000 (was OverflowError)", ["model", "--modes", "1000"]),
    ("simulate with 200 modes", ["simulate", "--modes", "200"]),
    ("40 modes over 10 ms: beyond the step budget", ["simulate", "--modes", "40", "--t-end", "1e-2"]),
    ("emptied chunk file, then resume", ["sweep", "spec.toml", "--store", "damaged.zarr", "--resume"]),
    ("deleted commit record, then resume", ["sweep", "spec.toml", "--store", "nocommits.zarr", "--resume"]),
    ("leftover of a killed creation", ["sweep", "spec.toml", "--store", "fresh.zarr"]),
    ("initial state too large for the bound", ["simulate", "--q-f0", "6e-5"]),
    ("initial state outside the bound", ["simulate", "--q-f0", "1e-2"]),
    ("horizon beyond the step budget", ["simulate", "--t-end", "100"]),
    ("scipy method out of steps", ["simulate", "--method", "scipy-RK45", "--max-steps", "200",
                                   "--t-end", "2e-4"]),
    ("--version", ["--version"]),
    ("a flag given a value", ["model", "--json", "true"]),
    # --- further bad inputs, every command --------------------------------------------------
    ("unknown option", ["model", "--bogus"]),
    ("mode count 0", ["model", "--modes", "0"]),
    ("mode count not an integer", ["model", "--modes", "two"]),
    ("unknown theory", ["model", "--theory", "nonlocal"]),
    ("negative length scale", ["model", "--length-scale", "-1e-6"]),
    ("missing config file", ["model", "--config", "missing.toml"]),
    ("config quantity of the wrong dimension", ["model", "--config", "kg.toml"]),
    ("config mode count beyond the limit", ["model", "--config", "modes50.toml"]),
    ("--mat with a wrong suffix", ["model", "--mat", "m.txt"]),
    ("--a with two values", ["design", "--a", "1", "1"]),
    ("gains violating eq. (26)", ["design", "--a", "1", "3", "1"]),
    ("missing gains file", ["design", "--gains-file", "none.json"]),
    ("gains file that is not JSON", ["design", "--gains-file", "afile"]),
    ("gains file and gain flags", ["design", "--gains-file", "gains.json", "--eps", "2"]),
    ("gains file of an unknown family", ["design", "--gains-file", "family.json"]),
    ("N-mode gains file with an unknown key", ["design", "--gains-file", "nmodekey.json"]),
    ("N-mode gains file with a list gain", ["design", "--gains-file", "nmodelist.json"]),
    ("N-mode gains on a plant with fewer modes", ["simulate", "--gains-file", "nmode.json", "--modes", "1"]),
    ("N-mode gains for a one-mode map", ["map", "--gains-file", "nmode.json", "--modes", "2"]),
    ("N-mode gains in a sweep's [gains] file", ["sweep", "nmode.toml", "--store", "n.zarr"]),
    ("unknown controller", ["simulate", "--controller", "mpc"]),
    ("unknown method", ["simulate", "--method", "euler"]),
    ("rtol out of range", ["simulate", "--rtol", "0"]),
    ("atol not positive", ["simulate", "--atol", "-1"]),
    ("horizon zero", ["simulate", "--t-end", "0"]),
    ("horizon NaN", ["simulate", "--t-end", "nan"]),
    ("max steps zero", ["simulate", "--max-steps", "0"]),
    ("bound zero", ["simulate", "--bound", "0"]),
    ("PD controller with CL gains", ["simulate", "--controller", "pd", "--a", "1", "1", "1"]),
    ("LQR controller with gains", ["simulate", "--controller", "lqr", "--eps", "2"]),
    ("--out with a figure suffix", ["simulate", "--out", "r.png"]),
    ("--out below a file", ["simulate", "--out", "afile/r.nc"]),
    ("robustness without --param", ["robustness"]),
    ("misspelt parameter", ["robustness", "--param", "lenght"]),
    ("parameter with zero nominal value", ["robustness", "--param", "length_scale"]),
    ("range not around 0", ["robustness", "--param", "length", "--range", "0.1", "0.2"]),
    ("grid too small", ["robustness", "--param", "length", "--grid", "3"]),
    ("plot suffix", ["robustness", "--param", "length", "--plot", "r.txt"]),
    ("distribution missing", ["montecarlo", "--param", "length"]),
    ("unknown distribution", ["montecarlo", "--param", "length=beta:1"]),
    ("empty uniform interval", ["montecarlo", "--param", "length=uniform:0.1:-0.1"]),
    ("zero samples", ["montecarlo", "--param", "length=uniform:-0.1:0.1", "--samples", "0"]),
    ("negative seed", ["montecarlo", "--param", "length=uniform:-0.1:0.1", "--seed", "-1"]),
    ("unknown interval", ["montecarlo", "--param", "length=uniform:-0.1:0.1", "--interval", "bayes"]),
    ("confirm zero samples", ["montecarlo", "--param", "length=uniform:-0.1:0.1", "--confirm", "0"]),
    ("spillover max modes 0", ["spillover", "--max-modes", "0"]),
    ("spillover max modes beyond the limit", ["spillover", "--max-modes", "61"]),
    ("spillover negative horizon", ["spillover", "--max-modes", "1", "--t-end", "-1"]),
    ("map unknown gain axis", ["map", "--axes", "abar2", "foo"]),
    ("map zero grid points", ["map", "--x", "1", "2", "0"]),
    ("map --out with a figure suffix", ["map", "--out", "m.png"]),
    ("sweep spec missing", ["sweep", "missing.toml", "--store", "a.zarr"]),
    ("sweep spec with an unknown section", ["sweep", "bad.toml", "--store", "a.zarr"]),
    ("sweep spec with [model] and [plant]", ["sweep", "twomodels.toml", "--store", "a.zarr"]),
    ("sweep spec giving a nominal value twice", ["sweep", "twonominal.toml", "--store", "a.zarr"]),
    ("sweep spec whose scenario is not a path", ["sweep", "scenario3.toml", "--store", "a.zarr"]),
    ("sweep spec naming a missing scenario file", ["sweep", "noscenario.toml", "--store", "a.zarr"]),
    ("sweep --cluster not local:N", ["sweep", "spec.toml", "--store", "a.zarr", "--cluster", "local:x"]),
    ("sweep --workers 0", ["sweep", "spec.toml", "--store", "a.zarr", "--workers", "0"]),
    ("sweep into an existing store without --resume", ["sweep", "spec.toml", "--store", "s.zarr"]),
    ("sweep resumed with another spec", ["sweep", "other.toml", "--store", "s.zarr", "--resume"]),
    ("sweep store path that is not a store", ["sweep", "spec.toml", "--store", "adir", "--resume"]),
    ("sweep --store names a file", ["sweep", "spec.toml", "--store", "afile"]),
    ("sweep scheduler unreachable", ["sweep", "spec.toml", "--store", "a.zarr", "--scheduler", "no-port"]),
    ("sweep of a store without --plot", ["sweep", "s.zarr"]),
    ("sweep --plot-output not one number per sample", ["sweep", "s.zarr", "--plot", "f.png", "--plot-output",
                                                       "x_final"]),
    ("tune without the uncertainty set", ["tune"]),
    ("implement without a sample rate", ["implement"]),
    ("spinup with too many modes", ["spinup", "--omega-s", "10", "--t-ramp", "15", "--modes", "41"]),
    ("certify: a delay without a sample rate", ["certify", "--uncertainty", "length=0.1", "--delay", "1e-7"]),
    ("certify: a counterexample", ["certify", "--uncertainty", "length=-0.1:0.0"]),
    ("warm-up of an unknown engine form", ["warm-up", "--form", "scalar-rk45/one-mode"]),
    ("study: no actuator limit in the study file", ["study", "notau.toml", "--out", "st"]),
    ("study: a range that is not [lo, hi]", ["study", "badrange.toml", "--out", "st"]),
    ("study --out names a file", ["study", "study.toml", "--out", "afile"]),
    ("study: a missing study file", ["study", "none.toml", "--out", "st"]),
    # --- the soft cases of issue 24 ------------------------------------------------------------
    ("a count above int64", ["simulate", "--max-steps", "1e20"]),
    ("a count that is not a whole number", ["simulate", "--max-steps", "1.5"]),
    ("horizon below a thousandth of the first period (subnormal)", ["simulate", "--t-end", "1e-320"]),
    ("horizon infinite", ["simulate", "--t-end", "inf"]),
    ("initial state not finite", ["simulate", "--q-f0", "nan"]),
    ("output name too long for the file system", ["simulate", "--out", "LONGNAME.nc"]),
    ("spin-up rate beyond the speed of sound", ["spinup", "--omega-s", "1e308", "--t-ramp", "15"]),
    ("spin-up ramp below a thousandth of the first period",
     ["spinup", "--omega-s", "10", "--t-ramp", "1e-300"]),
    ("reproduce onto a directory named summary.json", ["reproduce", "--out", "rdir"]),
    ("GPU sweep on a machine without a GPU", ["sweep", "spec.toml", "--store", "g.zarr", "--device", "gpu"]),
    ("a negative zero is printed as 0", ["simulate", "--bound", "-0"]),
    ("a 5000-character method name (cut)", ["simulate", "--method", "LONGWORD"]),
]

#: Cases run as on a machine without a CUDA GPU (``gpu_available`` is False), whatever this one has.
WITHOUT_GPU = {"GPU sweep on a machine without a GPU"}
#: Placeholders of long arguments: a 300-character file name, a 5000-character word.
LONG = {"LONGNAME": "n" * 300, "LONGWORD": "x" * 5000}


def read_only_dir(tmp: Path) -> Path:
    """A directory that refuses file creation: ``ro`` (chmod 555) for a user, ``/sys`` for root."""
    ro = tmp / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        fd, name = tempfile.mkstemp(dir=ro)
    except OSError:
        return Path("ro")
    os.close(fd)
    os.unlink(name)
    return Path("/sys")


def prepare(tmp: Path) -> Path:
    """Write the files the cases name into ``tmp``; return the read-only directory to use for RO."""
    from microbeam.cli import main

    (tmp / "spec.toml").write_text(SPEC)
    (tmp / "other.toml").write_text(SPEC.replace("9.0", "8.0"))
    (tmp / "bad.toml").write_text("[gain]\nabar2 = 1\n")
    (tmp / "twomodels.toml").write_text(SPEC + "[model]\nmodes = 2\n[plant]\nmodes = 2\n")
    (tmp / "twonominal.toml").write_text(SPEC + '[nominal]\nlength = "450 um"\n[device]\nlength = "460 um"\n')
    (tmp / "scenario3.toml").write_text(SPEC.replace("[sweep]\n", "[sweep]\nscenario = 3\n"))
    (tmp / "noscenario.toml").write_text(SPEC.replace("[sweep]\n", '[sweep]\nscenario = "none.toml"\n'))
    (tmp / "kg.toml").write_text('[device]\nlength = "500 kg"\n')
    (tmp / "modes50.toml").write_text("[model]\nmodes = 50\n")
    (tmp / "gains.json").write_text(json.dumps({"abar": [1, 1.8, 1], "epsbar": 1, "omegabar": 0.2}))
    nmode = {"family": "nmode", "design_modes": 2, "kappabar": 1.0, "sigmabar": 19.94, "betabar": 19.39,
             "epsbar": 0.1868, "omegabar": 91.12}
    (tmp / "nmode.json").write_text(json.dumps(nmode))
    (tmp / "family.json").write_text(json.dumps({**nmode, "family": "pid"}))
    (tmp / "nmodekey.json").write_text(json.dumps({**nmode, "abar": [1, 1.8, 1]}))
    (tmp / "nmodelist.json").write_text(json.dumps({**nmode, "sigmabar": [19.94, 20.0]}))
    (tmp / "nmode.toml").write_text(SPEC.replace("[gains]\n", '[gains]\nfile = "nmode.json"\n'))
    (tmp / "afile").write_text("not json\n")
    study = '[uncertainty]\nlength = [-0.1, 0.1]\n[hardware]\ntau_max = "100 pN*m"\nsample_rate = "2 MHz"\n'
    (tmp / "study.toml").write_text(study)
    (tmp / "notau.toml").write_text(study.replace('tau_max = "100 pN*m"\n', ""))
    (tmp / "badrange.toml").write_text(study.replace("[-0.1, 0.1]", "0.1"))
    (tmp / "adir").mkdir()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        for name in ("s.zarr", "damaged.zarr", "nocommits.zarr"):
            assert main(["sweep", "spec.toml", "--store", name, "--no-progress"]) == 0
    (tmp / "damaged.zarr" / "status" / "c" / "0").write_bytes(b"")
    shutil.rmtree(tmp / "nocommits.zarr" / "chunk_commits")
    (tmp / ".fresh.zarr.k1ll3d.creating").mkdir()  # a creation killed before it could rename
    (tmp / "rdir" / "summary.json").mkdir(parents=True)  # where reproduce writes a file
    return read_only_dir(tmp)


def run_case(argv: list[str], ro: Path, without_gpu: bool = False) -> tuple[int, str]:
    """Exit status and the message: the stderr line, or for a success the line that reports it."""
    from unittest import mock

    from microbeam.cli import main

    args = [a.replace("RO", str(ro)) for a in argv]
    for key, value in LONG.items():
        args = [a.replace(key, value) for a in args]
    out, err = io.StringIO(), io.StringIO()
    no_gpu = mock.patch("microbeam.integrate.gpu.gpu_available", lambda: False) if without_gpu else (
        contextlib.nullcontext())
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), no_gpu:
        code = main([*args, "--no-progress"] if args[0] == "sweep" else args)
    lines = [ln.strip() for ln in err.getvalue().splitlines() if ln.strip()]
    if code == 3:  # design lists every violated condition on a line of its own
        message = " / ".join(lines)
    elif code != 0 or (lines and argv[0] != "sweep"):
        message = lines[-1] if lines else ""
    else:
        text = [ln.strip() for ln in out.getvalue().splitlines() if ln.strip()]
        keep = [ln for ln in text if ln.startswith(("repaired:", "Plot written", "wrote", "microbeam "))]
        message = " ".join(keep[:2] + (["..."] if len(keep) > 2 else [])) or (text[0] if text else "")
    return code, " ".join(message.split()).replace(str(ro), "RO")


def table() -> list[tuple[str, str, int, str]]:
    """Every case: ``(case, command, exit status, message)``, run in a fresh temporary directory."""
    rows = []
    old = Path.cwd()
    with tempfile.TemporaryDirectory() as t:
        tmp = Path(t)
        os.chdir(tmp)
        try:
            ro = prepare(tmp)
            for case, argv in CASES:
                code, message = run_case(argv, ro, case in WITHOUT_GPU)
                rows.append((case, "microbeam " + " ".join(argv), code, message))
        finally:
            os.chdir(old)
            (tmp / "ro").chmod(0o755)
    return rows


def markdown(rows) -> str:
    """The rows as a markdown table."""
    def cell(s: str) -> str:
        return s.replace("|", "\\|")

    out = ["| case | command | exit | message |", "|---|---|---:|---|"]
    out += [f"| {cell(c)} | `{cell(cmd)}` | {code} | {cell(msg)} |" for c, cmd, code, msg in rows]
    return "\n".join(out)


if __name__ == "__main__":
    sys.stdout.write(markdown(table()) + "\n")
