"""``study.json``: the answer of a study, its comparison table and the plain verdicts (docs/study.md).

:func:`summarise` turns the stage records of :func:`microbeam.study.run.run_study` into the one
dictionary the report renders and ``study.json`` stores: the tuned design's gains and what it is
certified on, its margins, peak torque and minimum sample rate, the nonlinear confirmation, the
comparison of every design on the same truth plant and hardware, and one sentence per criterion on
which another design beats the tuned controlled Lagrangian. :func:`write_outputs` writes
``study.json``, ``report.html`` and the figures.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from microbeam import __version__
from microbeam.docstrings import filldoc
from microbeam.figures.study import COMPARISON_CRITERIA
from microbeam.model.assembly import HubBeamModel
from microbeam.model.plant import Plant
from microbeam.study.spec import StudySpec

__all__ = ["summarise", "verdicts", "write_outputs"]

REFERENCE = "tuned"

def verdicts(rows: list[dict], reference: str = REFERENCE) -> list[str]:
    """Plain sentences: every criterion on which another design beats the reference.

    Parameters
    ----------
    rows : list of dict
        The comparison rows (``name`` and the criteria of
        :data:`~microbeam.figures.study.COMPARISON_CRITERIA`, the report's columns).
    reference : str
        The design compared with.

    Returns
    -------
    list of str
        One sentence per (design, criterion) where the design is strictly better.
    """
    ref = next((r for r in rows if r["name"] == reference), None)
    if ref is None:
        return []
    out = []
    for c in COMPARISON_CRITERIA:
        b = c.score(c.value(ref))
        for r in rows:
            a = c.score(c.value(r))
            if r["name"] == reference or math.isnan(a):
                continue
            if math.isnan(b) or ((a > b) if c.larger else (a < b)):
                digits = next((d for d in range(4, 13) if f"{a:.{d}g}" != f"{b:.{d}g}"), 12)
                shown = f"{b:.{digits}g}" if math.isfinite(b) else ("-" if math.isnan(b) else str(b))
                out.append(f"{r['name']} beats {reference} on the {c.label}: {a:.{digits}g} against {shown}"
                           f"{' ' + c.unit if c.unit not in ('', '1') else ''}.")
    return out


def _row(name: str, rec: dict) -> dict:
    if "skipped" in rec:
        return {"name": name, "skipped": rec["skipped"]}
    conf = rec["confirmation"]
    return {"name": name, "worst_case_decay_rate_1_s": rec["worst_case_decay_rate_1_s"],
            "worst_case_point": rec["certificate"]["worst_case_point"], "stable_on_set": rec["stable_on_set"],
            "margins": rec["margins"], "min_sample_rate_hz": rec["min_sample_rate_hz"],
            "peak_torque_N_m": rec["peak_torque_N_m"], "converged": conf["converged"],
            "confirmation_status": conf["status"], "noise_rms": rec["noise"],
            "saturation_region": rec["saturation_region"]}


def _certified_on(spec: StudySpec, plant: Plant) -> dict:
    hw, m = spec.hardware, plant.model
    return {"n_modes": plant.n_modes, "kinetics": str(m.kinetics), "nonlinearity": str(m.nonlinearity),
            "damping_ratio": float(getattr(spec.device, "damping_ratio", 0.0)), "sample_rate_hz": hw.rate_hz,
            "delay_s": hw.delay_s, "delay_samples": hw.delay, "tau_max_N_m": hw.tau_max,
            "observer": hw.observer, "linearised": True,
            "note": ("stability over the set is certified on the linearised sampled loop of this plant; the "
                     "torque limit enters the nonlinear confirmation and the saturation region, not the "
                     "certificate")}


def _assumptions(spec: StudySpec, plant: Plant) -> list[str]:
    zeta = float(getattr(spec.device, "damping_ratio", 0.0))
    hw = spec.hardware
    out = [
        f"the truth plant is the {plant.n_modes}-mode {plant.model.kinetics} x {plant.model.nonlinearity} "
        f"model; beam modes beyond {plant.n_modes} are not in it",
        ("structural damping: none (every beam mode undamped)" if zeta == 0
         else f"structural damping: modal damping ratio {zeta:g} (Q = {1 / (2 * zeta):.4g}) on every "
              f"beam mode"),
        "stability over the set is that of the loop linearised at the set point (eq. 27); large motions "
        "are checked by the nonlinear saturated runs only",
        f"the controller runs at {hw.rate_hz:.6g} Hz with a zero-order hold and {hw.delay:g} sample(s) of "
        f"computation delay",
        ("the law reads the exact design state (full-state feedback)" if hw.observer == "none"
         else f"the law reads a {hw.observer} observer of sensors {', '.join(hw.sensors)}; the "
              f"ball-arithmetic proof covers full-state feedback only"),
        "noise and quantisation enter the noise RMS only" if not hw.noiseless else "no noise or quantisation",
        "the tuned and robust gains are the best found by their searches, not proven optima",
        f"every design is given {100 * (1 - spec.torque_headroom):g} % of tau_max on the linearised sampled "
        f"model (torque_headroom {spec.torque_headroom:g}); the saturated nonlinear run checks the real peak "
        f"against tau_max",
    ]
    return out


def _verdict(spec: StudySpec, plant: Plant, tuned: dict, row: dict, proof: dict | None,
             beaten: list[str]) -> str:
    hw = spec.hardware
    where = (f"the {plant.n_modes}-mode {plant.model.kinetics} x {plant.model.nonlinearity} plant sampled at "
             f"{hw.rate_hz:.4g} Hz with {hw.delay:g} sample(s) of delay")
    if not row.get("stable_on_set"):
        head = (f"The tuned controlled Lagrangian is NOT stable over the whole set on {where} (worst decay "
                f"{row['worst_case_decay_rate_1_s']:.4g} 1/s at {row['worst_case_point']}).")
    else:
        pv = (proof or {}).get("verdict")
        head = (f"The tuned controlled Lagrangian is stable over the whole set on {where} (worst decay "
                f"{row['worst_case_decay_rate_1_s']:.4g} 1/s; ball-arithmetic proof: {pv}).")
    peak = row.get("peak_torque_N_m")
    within = peak is not None and peak <= hw.tau_max * (1 + 1e-9)
    parts = [head, f"Peak commanded torque {peak:.4g} N m {'within' if within else 'ABOVE'} tau_max = "
             f"{hw.tau_max:.4g} N m." if peak is not None else "Peak torque not available.",
             "The saturated nonlinear run converged." if row.get("converged")
             else "The saturated nonlinear run did NOT converge."]
    if not tuned.get("feasible", True):
        parts.append("Some hardware constraint is violated (see the hardware table).")
    parts.append(f"{len(beaten)} comparison(s) lost to another design." if beaten
                 else "No other design beats it on any criterion.")
    return " ".join(parts)


def _proof(proof: dict | None) -> dict | None:
    """The proof of :func:`~microbeam.control.tune.proof.prove_design` with its loops keyed by name."""
    if proof is None:
        return None
    loops = {lp["loop"]: {**lp, "boxes": lp["sub_boxes"]} for lp in proof["loops"]}
    return {**proof, "loops": loops}


@filldoc
def summarise(spec: StudySpec, plant: Plant, model: HubBeamModel, records: dict, stages: dict, *,
              seconds: float) -> dict:
    """The ``study.json`` dictionary (module docstring).

    Parameters
    ----------
    {study_spec}
    {plant_truth}
    {model_study}
    records : dict
        Stage name -> record (:func:`microbeam.study.run.run_study`).
    stages : dict
        Stage name -> ``{"seconds", "resumed"}``.
    seconds : float
        Wall time of this run [s].

    Returns
    -------
    dict
        The study (schema in docs/study.md).
    """
    tuned = records["tune"]
    rows = [_row(d, records[f"measure-{d}"]) for d in spec.designs]
    measured = [r for r in rows if "skipped" not in r]
    beaten = verdicts(measured)
    me = records["measure-tuned"]
    row = _row("tuned", me)
    design = {"name": REFERENCE, "gains": tuned["gains"], "converged": tuned["converged"],
              "optimality": tuned["optimality"], "feasible": tuned["feasible"],
              "constraints": tuned["constraints"]}
    return {
        "microbeam_version": __version__,
        "seconds": seconds,
        "study": spec.to_dict(),
        "verdict": _verdict(spec, plant, tuned, row, tuned["proof"], beaten),
        "design": design,
        "gains": tuned["gains"],
        "worst_case_decay_rate_1_s": row["worst_case_decay_rate_1_s"],
        "worst_case_point": row["worst_case_point"],
        "stable_on_set": row["stable_on_set"],
        "certified_on": _certified_on(spec, plant),
        "proof": _proof(tuned["proof"]),
        "margins": row["margins"],
        "peak_torque_N_m": row["peak_torque_N_m"],
        "min_sample_rate_hz": row["min_sample_rate_hz"],
        "converged": bool(tuned["converged"]),
        "confirmation": me["confirmation"],
        "noise": me["noise"],
        "saturation_region": me["saturation_region"],
        "comparison": {"reference": REFERENCE, "budget_N_m": spec.torque_budget, "tau_max_N_m": spec.tau_max,
                       "designs": rows,
                       "verdicts": beaten},
        "designs": {k: v for k, v in records["designs"].items()},
        "assumptions": _assumptions(spec, plant),
        "stages": stages,
        "files": [],
    }


def _decay_lines(spec: StudySpec, plant: Plant, model: HubBeamModel, records: dict) -> tuple[dict, dict, str]:
    """Sampled decay along the first uncertain parameter (others nominal), per design."""
    from microbeam.control.tune.sampled import sampled_decays
    from microbeam.study.designs import build_design

    unc = spec.uncertainty
    lo, hi = unc.lo[0], unc.hi[0]
    pts = np.zeros((61, unc.dimension))
    pts[:, 0] = np.linspace(lo, hi, 61)
    deltas, decay = {}, {}
    for d in spec.designs:
        src = records["tune"] if d == "tuned" else records["designs"].get(d, {})
        if "skipped" in src:
            continue
        ctrl = build_design(d, src, model)
        deltas[d], decay[d] = pts[:, 0], sampled_decays(plant, ctrl, unc, pts, spec.hardware)
    return deltas, decay, unc.names[0]


@filldoc
def write_outputs(study: dict, spec: StudySpec, plant: Plant, model: HubBeamModel, records: dict,
                  out: Path) -> None:
    """Write ``study.json``, ``report.html`` and the figures of ``study`` into ``out``.

    Parameters
    ----------
    study : dict
        :func:`summarise`'s result (its ``files`` list is filled in).
    {study_spec}
    {plant_truth}
    {model_study}
    records : dict
        The stage records (the figures recompute the decay along the set from them).
    out : Path
        The study's directory.
    """
    import io

    import xarray as xr

    from microbeam.figures.save import save_figure_as
    from microbeam.figures.study import comparison_bars, confirmation, decay_over_set
    from microbeam.io import write_json_atomic
    from microbeam.report.study import write_study_report

    figs = {}
    deltas, decay, name = _decay_lines(spec, plant, model, records)
    ds = xr.open_dataset(out / "confirmation-tuned.nc")
    try:
        made = {
            "decay_over_set": decay_over_set(deltas, decay, name),
            "confirmation": confirmation(ds.time.values, ds.tip_deflection.values, ds.tau_sent.values,
                                         ds.energy.values, spec.tau_max),
            "comparison": comparison_bars([r for r in study["comparison"]["designs"] if "skipped" not in r]),
        }
    finally:
        ds.close()
    files = [f"confirmation-{d}.nc" for d in spec.designs if (out / f"confirmation-{d}.nc").exists()]
    for key, fig in made.items():
        save_figure_as(fig, out / f"{key}.png")
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=110)
        figs[key] = buf.getvalue()
        files.append(f"{key}.png")
    files += ["study.json", "report.html"]
    study["files"] = files
    write_json_atomic(study, out / "study.json")
    write_study_report(study, figs, out / "report.html")
