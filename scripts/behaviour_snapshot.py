"""Record or compare what every CLI command prints (``--json``) and writes, to show behaviour unchanged.

``record DIR`` runs a fixed list of CLI invocations and stores their JSON output and the data
variables of the files they write (NetCDF datasets, Zarr sweep stores) in ``DIR``.
``compare DIR`` runs the same invocations with the installed package and compares them with
the recording: the same JSON keys and the same numbers to round-off (``rtol = 1e-9``; values
found by a root finder to a tolerance ``xtol`` are compared to ``2 xtol``; dimensionless
error measures such as an energy drift to ``1e-12``), the same data variables in the files
(norm-wise: ``max |new - old| <= 1e-9 max |old|``, a time derivative against its companion's
scale). Timing keys (``seconds``, ``elapsed_s``, ...) are skipped, and the differences that are
the point of a change are listed, with the reason, in :data:`INTENDED_CHANGES`.

The recording of version 0.1.0 lives in ``tests/data/golden-0.1.0`` and
``tests/test_behaviour_unchanged.py`` compares against it (all cases but ``reproduce``,
which ``python scripts/behaviour_snapshot.py compare tests/data/golden-0.1.0 --all`` checks).

Usage::

    python scripts/behaviour_snapshot.py record DIR [--all]
    python scripts/behaviour_snapshot.py compare DIR [--all] [--case NAME ...]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import sys
import tempfile
from pathlib import Path
from typing import NamedTuple

import numpy as np

SWEEP_GRID = """
[sweep]
design = "grid"
chunk_size = 4

[horizon]
periods = 3

[gains]
abar2 = { values = [1.5, 1.9136, 9.0] }
omegabar = { values = [0.1, 0.3] }

[device]
length = { values = [-0.05, 0.0] }

[initial]
q_f0 = { values = ["1e-7 m", "3e-7 m"] }
"""

SWEEP_RANDOM = """
[sweep]
design = "random"
samples = 20
seed = 3
chunk_size = 8

[plant]
modes = 2

[horizon]
t_end = "0.05 ms"

[solver]
coarse_points = 5

[gains]
abar2 = { min = 1.2, max = 1.95 }
epsbar = { min = 0.5, max = 2.0, scale = "log" }

[device]
youngs_modulus = { min = -0.05, max = 0.05, target = "both" }
"""

#: (name, argv, files written: list of (flag value placeholder, kind))
CASES: list[tuple[str, list[str]]] = [
    ("model", ["model", "--json"]),
    ("model_3modes", ["model", "--modes", "3", "--json"]),
    ("model_couple_stress", ["model", "--theory", "couple-stress", "--length-scale", "1e-6", "--json"]),
    ("model_strain_gradient", ["model", "--theory", "strain-gradient", "--length-scale", "5e-7",
                               "--modes", "2", "--json"]),
    ("design", ["design", "--json"]),
    ("design_a", ["design", "--a", "1", "1.5", "1", "--eps", "2", "--omega", "0.3", "--json"]),
    ("design_invalid", ["design", "--a", "1", "3", "1", "--json"]),
    ("simulate_cl", ["simulate", "--t-end", "5e-4", "--json", "--out", "{tmp}/cl.nc"]),
    ("simulate_cl_2modes", ["simulate", "--t-end", "3e-4", "--modes", "2", "--json"]),
    ("simulate_pd", ["simulate", "--controller", "pd", "--t-end", "3e-4", "--json"]),
    ("simulate_lqr", ["simulate", "--controller", "lqr", "--t-end", "3e-4", "--modes", "2", "--json"]),
    ("simulate_scipy", ["simulate", "--method", "scipy-DOP853", "--t-end", "2e-4", "--json"]),
    ("robustness_length", ["robustness", "--param", "length", "--grid", "61", "--json"]),
    ("robustness_density_2modes", ["robustness", "--param", "density", "--modes", "2", "--grid", "41",
                                   "--json"]),
    ("montecarlo", ["montecarlo", "--param", "length=uniform:-0.1:0.1", "--param",
                    "density=normal:0.02", "--samples", "400", "--seed", "5", "--json"]),
    ("spillover", ["spillover", "--max-modes", "3", "--t-end", "2e-4", "--json"]),
    ("map", ["map", "--x", "1.6", "1.9", "3", "--y", "0.9", "1.1", "2", "--grid", "41", "--json",
             "--out", "{tmp}/map.nc"]),
    ("sweep_grid", ["sweep", "{tmp}/grid.toml", "--store", "{tmp}/grid.zarr", "--workers", "1",
                    "--no-progress", "--json"]),
    ("sweep_random", ["sweep", "{tmp}/random.toml", "--store", "{tmp}/random.zarr", "--workers", "1",
                      "--no-progress", "--json"]),
    ("reproduce", ["reproduce", "--out", "{tmp}/repro", "--json"]),
]
SLOW = {"reproduce"}

#: JSON keys whose values depend on wall time or on where the files went.
SKIP_KEYS = {"seconds", "elapsed_s", "samples_per_second", "store", "out", "plot", "files",
             "microbeam_version"}
#: Data variables that hold wall times.
SKIP_VARS = {"chunk_seconds"}
#: Keys computed by a root finder to an absolute tolerance: compared to 2 * that tolerance.
ROOT_KEYS = {"critical_lower": 2e-6, "critical_upper": 2e-6, "critical": 2e-6, "delta": 2e-6}

#: Differences that are the point of a change, with the reason: ``(case, where) -> why`` accepts any
#: difference at exactly that JSON path or ``file:variable``; ``(case, where) -> (why, max_rel)`` accepts
#: only a numeric difference of at most ``max_rel`` (relative to the old value, or to the variable's
#: scale in a file), and ``where`` may then end with ``*`` (a prefix; the longest matching prefix
#: decides). Missing variables, new shapes, changed keys are never accepted by a bounded entry.
_DOP853 = ("issue 14: the default method of simulate() and of the simulate and spillover commands is "
           "DOP853 (DOPRI5 before), chosen by measured work; results move within the integration error of "
           "either method at rtol 1e-8, which benchmarks/check_default_method.py measures against a "
           "reference at rtol 1e-13")
_STEPS = "issue 14: DOP853 takes about six times fewer steps than DOPRI5 at the same tolerance"
INTENDED_CHANGES: dict[tuple[str, str], str | tuple[str, float]] = {
    ("simulate_scipy", ".n_accepted"): "the scipy runners step the solver themselves and count the steps "
                                       "(0.1.0 reported -1)",
    ("simulate_scipy", ".message"): "one Status vocabulary: the scipy runners report the engine's messages",
    ("sweep_grid", ".spec_hash"): "one set of solver defaults: the sweep's default bound is 1e3 like "
                                  "every other integration (0.1.0: 1e6), and the nominal device has two "
                                  "more fields (hub_radius, tip_mass), so a default spec hashes differently",
    ("sweep_random", ".spec_hash"): "as sweep_grid",
    ("sweep_grid", "grid.zarr:+coord:state"): "issue 24 (CF metadata): the state dimension of x_final and "
                                              "x_coarse has a coordinate (0..2N+1, named in flag_meanings)",
    ("sweep_random", "random.zarr:+coord:state"): "as sweep_grid",
    ("sweep_grid", "grid.zarr:settling_time"): (
        "issue 14: the kernels' stage sums are generated with the tableau coefficients as literals "
        "(integrate/rk_codegen), which changes round-off; the settling time, found by root-finding on "
        "the dense output, moves by 1.2e-9 of its scale (every other variable < 1e-9)", 1e-8),
    **{(case, key): _STEPS for case in ("simulate_cl", "simulate_cl_2modes", "simulate_pd", "simulate_lqr")
       for key in (".n_accepted", ".message")},
    **{(case, ".*"): (_DOP853, 1e-5)
       for case in ("simulate_cl", "simulate_cl_2modes", "simulate_pd", "simulate_lqr")},
    ("simulate_cl", "cl.nc:*"): (_DOP853, 1e-7),
    ("spillover", ".worst_response.*"): (_DOP853 + "; the largest, 1.1e-4, is the envelope of the third "
                                         "mode, 2000 times smaller than the first", 2e-4),
    ("reproduce", "repro/*"): (_DOP853.replace("rtol 1e-8", "rtol 1e-10") + " (here 1e-9 to 7e-9 of "
                               "each variable's scale)", 2e-8),
    ("reproduce", "repro/figure4_-0.09.nc:*"): (
        "as repro/*, on the growing, unstable Fig. 4 run at l~ = -0.09 (its error grows with it: DOPRI5 "
        "6.5e-6, DOP853 5.9e-7 against the reference)", 3e-5),
    ("reproduce", ".claims[0].value"): ("as repro/*: the Fig. 2 energy drift max |dE-hat|/E-hat at rtol "
                                        "1e-10 is 5.1e-10 with DOP853, 2.0e-9 with DOPRI5", 0.9),
    ("reproduce", ".claims[3].value"): ("as repro/* (Fig. 3 residual peak of q_f, 2e-7 relative)", 1e-6),
    ("reproduce", ".claims[6].value"): ("as repro/* (Fig. 3 final hub angle, 4e-7 relative)", 1e-6),
    **{("reproduce", f".claims[{i}].value.nonlinear"): (
        "as repro/*: a growth rate fitted to the nonlinear run (2e-8 relative)", 1e-6) for i in (8, 9, 10)},
    ("reproduce", ".initial_condition.note"): "the docs no longer cite a file outside the repository",
    ("reproduce", ".claims[2].claim"): "issue 10: Fig. 2(d) is a band of nested ellipses (two-frequency "
                                       "motion on the invariant set of constant E-hat), not a closed orbit",
    ("reproduce", ".claims[2].quantity"): "issue 10: tested by the energy drift and a two-sinusoid fit of "
                                          "q_f(t) instead of a peak ratio that cannot see whether the orbit "
                                          "closes",
    ("reproduce", ".claims[2].value"): "issue 10: the values of that test (a dict) instead of the peak ratio",
}
#: Keys a later version adds to an output (the old keys keep their values), with the reason.
ADDED_KEYS: dict[str, str] = {
    "kinetics": "issue 11: the model's kinetic energy is a choice (paper, conventional, full)",
    "nonlinearity": "issue 11: the geometric nonlinearity is a choice (stretching, inextensible, linear)",
    "clamp": "issue 11: the clamp condition of the basis is a choice (natural, kong)",
    "hub_radius": "issue 11: device parameter, default 0 (the paper's eq. 2)",
    "tip_mass": "issue 11: device parameter, default 0",
    "damping_ratio": "issue 20: device parameter (modal structural damping ratio zeta), default 0: undamped",
    "damping": "issue 20: model reports its modal damping matrix D [N s/m] (zeros when undamped)",
    "margins": "issue 20: design reports gain, phase, disk and delay margins at the plant input",
    "design_nonlinearity": "issue 11: simulate reports the cubic the controller was designed with",
    "plant": "issue 11: reproduce names the plant it judged the controller on (kinetics x nonlinearity)",
    "t_stop_s": "issue 10: simulate reports where the integrator stopped beside the last saved sample",
    "theory": "issue 10: simulate takes --theory/--length-scale and reports the theory",
    "gains": "issue 10: map reports the base gains (they may come from --gains-file)",
    "repairs": "issue 10: a resume checks the store and lists what it repaired",
    "max_slope": "issue 23: simulate and spinup report the largest beam slope |w'| of the run",
    "validity": "issue 23: simulate and spinup say when the slope passed the models' validity (|w'| <= 0.3)",
}
#: Data variables a later version adds to a file it writes, with the reason.
ADDED_VARS: dict[str, str] = {
    "chunk_digests": "issue 10: the sweep store records a CRC-32 per chunk and output (damaged chunks are "
                     "detected on resume)",
}
#: Files written under a new name: new name -> the name of the recording (compared with it).
RENAMED_FILES: dict[str, str] = {
    f"repro/figure4_-0.0{k}.nc": f"repro/figure4_0.0{k}.nc" for k in (6, 7, 9)  # issue 10: keep the sign
}
#: JSON paths (a prefix match) whose numbers are dimensionless measures of round-off or integration
#: error (an energy drift, a residual real part): compared to an absolute 1e-12, not relatively.
ABSOLUTE_PATHS = {".claims": 1e-12}
#: Variables that are time derivatives of another: compared relative to that one's scale per time.
COMPANIONS = {"energy_rate": "energy", "energy_rate_predicted": "energy"}

FILES = {"simulate_cl": ["cl.nc"], "map": ["map.nc"], "sweep_grid": ["grid.zarr"],
         "sweep_random": ["random.zarr"],
         "reproduce": ["repro/figure2.nc", "repro/figure3.nc", "repro/figure4_-0.06.nc",
                       "repro/figure4_-0.07.nc", "repro/figure4_-0.09.nc"]}


def _run(argv: list[str], tmp: Path) -> tuple[int, object]:
    from microbeam.cli import main

    (tmp / "grid.toml").write_text(SWEEP_GRID)
    (tmp / "random.toml").write_text(SWEEP_RANDOM)
    args = [a.replace("{tmp}", str(tmp)) for a in argv]
    buf, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(err):
        code = main(args)
    text = buf.getvalue()
    try:
        return code, json.loads(text) if text.strip() else None
    except json.JSONDecodeError:
        return code, text


def _data_vars(path: Path) -> dict[str, np.ndarray]:
    import xarray as xr

    ds = xr.open_zarr(path) if path.suffix == ".zarr" else xr.open_dataset(path)
    with ds:
        out = {k: np.asarray(v.values) for k, v in ds.data_vars.items() if k not in SKIP_VARS}
        out.update({f"coord:{k}": np.asarray(v.values) for k, v in ds.coords.items()})
    # long time series: every 8th sample is plenty to see a change, and keeps the recording small
    return {k: v[::8] if v.ndim and v.shape[0] > 1000 else v for k, v in out.items()}


def _file_key(name: str) -> str:
    """The recording's key of a written file (a renamed file keeps the key of its recording)."""
    return RENAMED_FILES.get(name, name).replace("/", "__")


def record(directory: Path, cases: list[tuple[str, list[str]]]) -> None:
    directory.mkdir(parents=True, exist_ok=True)
    for name, argv in cases:
        with tempfile.TemporaryDirectory() as t:
            tmp = Path(t)
            code, out = _run(argv, tmp)
            (directory / f"{name}.json").write_text(json.dumps({"exit": code, "stdout": out}, indent=1))
            for f in FILES.get(name, []):
                arrays = _data_vars(tmp / f)
                np.savez_compressed(directory / f"{name}__{_file_key(f)}.npz", **arrays)
        print(f"recorded {name} (exit {code})")


def _close(a: float, b: float, atol: float) -> bool:
    if math.isnan(a) and math.isnan(b):
        return True
    return math.isclose(a, b, rel_tol=1e-9, abs_tol=atol)


def intended_entry(case: str, where: str, rel: float | None) -> tuple[str, str] | None:
    """The entry of :data:`INTENDED_CHANGES` that accepts a difference, as ``(key, why)``, or None.

    ``where`` is the JSON path or ``file:variable`` of the difference and ``rel`` its measured
    relative size (None for a difference that is not a number: keys, shapes, text).
    """
    entry = INTENDED_CHANGES.get((case, where))
    key = where
    if entry is None:
        prefixes = [w for (c, w) in INTENDED_CHANGES if c == case and w.endswith("*")
                    and where.startswith(w[:-1])]
        if not prefixes:
            return None
        key = max(prefixes, key=len)
        entry = INTENDED_CHANGES[(case, key)]
    if isinstance(entry, str):
        return None if key.endswith("*") else (key, entry)
    why, max_rel = entry
    return (key, why) if rel is not None and rel <= max_rel else None


class Difference(NamedTuple):
    """One difference: where it is (JSON path, or ``file:variable``), what it says, and its relative
    size when it is a number (None for keys, shapes, text)."""

    where: str
    text: str
    rel: float | None = None


def _is_number(value) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def diff_json(old, new, path: str = "", atol: float = 0.0) -> list[Difference]:
    """Differences between two JSON values (keys, types, numbers to round-off)."""
    for prefix, tol in ABSOLUTE_PATHS.items():
        if path.startswith(prefix):
            atol = max(atol, tol)
    if isinstance(old, dict) and isinstance(new, dict):
        out = []
        if set(old) - SKIP_KEYS != set(new) - SKIP_KEYS - (set(ADDED_KEYS) - set(old)):
            out.append(Difference(path or ".", f"{path or '.'}: keys differ: only old "
                                  f"{sorted(set(old) - set(new))}, only new {sorted(set(new) - set(old))}"))
        for k in sorted((set(old) & set(new)) - SKIP_KEYS):
            out += diff_json(old[k], new[k], f"{path}.{k}", ROOT_KEYS.get(k, atol))
        return out
    if isinstance(old, list) and isinstance(new, list):
        if len(old) != len(new):
            return [Difference(path, f"{path}: lengths {len(old)} != {len(new)}")]
        n = len(old)
        if n and all(isinstance(m, list) and len(m) == n and all(
                isinstance(r, list) and len(r) == n and all(_is_number(v) for v in r) for r in m)
                for m in (old, new)):
            # a square matrix: entry (i, j) against sqrt(|a_ii a_jj|), the scale of a symmetric matrix's
            # entries (the round-off of a zero off-diagonal is no change; every diagonal entry counts)
            d = [abs(float(old[i][i])) for i in range(n)]
            return [diff for i in range(n) for j in range(n) for diff in diff_json(
                old[i][j], new[i][j], f"{path}[{i}][{j}]", max(atol, 1e-9 * math.sqrt(d[i] * d[j])))]
        out = []
        for i, (a, b) in enumerate(zip(old, new, strict=True)):
            out += diff_json(a, b, f"{path}[{i}]", atol)
        return out
    text = f"{path}: {old!r} != {new!r}"
    if _is_number(old) and _is_number(new):
        a, b = float(old), float(new)
        if _close(a, b, max(atol, 1e-300)):
            return []
        finite = math.isfinite(a) and math.isfinite(b)
        rel = (abs(b - a) / abs(a) if a else math.inf) if finite else None
        return [Difference(path, text, rel)]
    return [] if old == new else [Difference(path, text)]


def _scale(arrays: dict, k: str) -> float:
    """The magnitude a variable's differences are measured against (norm-wise comparison)."""
    a = np.asarray(arrays[k], dtype=float)
    own = float(np.nanmax(np.abs(a))) if np.isfinite(a).any() else 0.0
    base = COMPANIONS.get(k)
    if base in arrays and "coord:time" in arrays:
        t = np.asarray(arrays["coord:time"], dtype=float)
        span = float(t[-1] - t[0]) if t.size > 1 else 1.0
        own = max(own, float(np.nanmax(np.abs(arrays[base]))) / span)
    return own


def diff_arrays(old: dict, new: dict, name: str, file: str) -> list[Difference]:
    """Differences of data variables: ``max |new - old| <= 1e-9 max |old|`` per variable (norm-wise)."""
    label = f"{name}:{file}"
    out = []
    for k in sorted(set(old) - set(new)):  # one difference per variable, so each can be intended
        out.append(Difference(f"{file}:-{k}", f"{label}: variable {k} is gone"))
    for k in sorted(set(new) - set(old)):
        out.append(Difference(f"{file}:+{k}", f"{label}: new variable {k}"))
    for k in sorted(set(old) & set(new)):
        a, b = np.asarray(old[k]), np.asarray(new[k])
        where = f"{file}:{k}"
        if a.shape != b.shape:
            out.append(Difference(where, f"{label}:{k}: shapes {a.shape} != {b.shape}"))
        elif a.dtype.kind in "fc":
            same_nan = np.array_equal(np.isnan(a), np.isnan(b))
            err = float(np.nanmax(np.abs(a - b))) if same_nan and np.isfinite(a).any() else 0.0
            scale = _scale(old, k)
            if not same_nan:
                out.append(Difference(where, f"{label}:{k}: NaN pattern differs"))
            elif err > 1e-9 * scale:
                rel = err / (scale or 1)
                out.append(Difference(where, f"{label}:{k}: values differ (max |diff| / scale = {rel:.3g})",
                                      rel))
        elif not np.array_equal(a, b):
            out.append(Difference(where, f"{label}:{k}: values differ"))
    return out


def compare(directory: Path, cases: list[tuple[str, list[str]]]) -> tuple[list[str], list[str], set]:
    """Rerun ``cases``: the differences from the recording in ``directory``, the intended ones, and the
    keys ``(case, where)`` of :data:`INTENDED_CHANGES` that accepted at least one difference."""
    problems, intended, used = [], [], set()
    for name, argv in cases:
        rec = json.loads((directory / f"{name}.json").read_text())
        with tempfile.TemporaryDirectory() as t:
            tmp = Path(t)
            code, out = _run(argv, tmp)
            if code != rec["exit"]:
                problems.append(f"{name}: exit {code} != {rec['exit']}")
            found = [d._replace(text=f"{name}: {d.text}") for d in diff_json(rec["stdout"], out)]
            for f in FILES.get(name, []):
                old = dict(np.load(directory / f"{name}__{_file_key(f)}.npz", allow_pickle=False))
                new = {k: v for k, v in _data_vars(tmp / f).items() if k in old or k not in ADDED_VARS}
                found += diff_arrays(old, new, name, f)
            for d in found:
                hit = intended_entry(name, d.where, d.rel)
                if hit:
                    used.add((name, hit[0]))
                    intended.append(f"{d.text} [intended: {hit[1]}]")
                else:
                    problems.append(d.text)
    return problems, intended, used


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("action", choices=("record", "compare"))
    ap.add_argument("directory", type=Path)
    ap.add_argument("--all", action="store_true", help="include the slow cases (reproduce)")
    ap.add_argument("--case", action="append", help="only these cases")
    a = ap.parse_args(argv)
    cases = [c for c in CASES if (a.all or c[0] not in SLOW) and (not a.case or c[0] in a.case)]
    if a.action == "record":
        record(a.directory, cases)
        return 0
    problems, intended, _ = compare(a.directory, cases)
    for p in intended + problems:
        print(p)
    print(f"{len(cases)} cases compared: {len(problems)} difference(s), {len(intended)} intended change(s)")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
