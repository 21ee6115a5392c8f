"""``microbeam study``: from a device, its uncertainty and its hardware to a design one could build.

:func:`run_study` runs the chain of docs/study.md in stages, each stored in ``OUT/stages/`` as soon
as it is complete (atomically, with the study's hash), so a killed study continues where it
stopped and a changed study file is refused rather than mixed with old results:

1. ``tune`` -- the controlled-Lagrangian gains tuned **on the loop the hardware closes**: the truth
   plant (every mode, its kinetics and nonlinearity), sampled at the hardware's rate with its
   delay (:mod:`microbeam.control.tune.sampled`), the peak commanded torque within the budget
   ``(1 - torque_headroom) tau_max``,
   the sample-rate budget and margin floors checked; with the ball-arithmetic proof of the sampled
   loop over the whole set (:func:`~microbeam.control.tune.proof.prove_design`).
2. ``designs`` -- the comparison designs at the same budget: the paper's default gains, the LQR
   whose peak torque is the budget (:func:`~microbeam.control.budget.lqr_at_peak_torque`) and
   the robust static state feedback (:func:`~microbeam.control.robust.design_robust_feedback`).
3. ``measure-<design>`` -- one row per design (:func:`~microbeam.study.designs.measure_design`).
4. ``study.json``, ``report.html``, the confirmation dataset and the figures.

The outputs are one all-or-nothing result set (:mod:`microbeam.resultset`): a run first removes
the manifest (and ``study.json``, ``report.html``) of an earlier complete study in ``OUT``, and
writes the manifest with the digests of every output last, so a study killed while it rewrites a
complete folder never leaves a mixed set that
:func:`~microbeam.resultset.check_result_set` takes for complete.
"""

from __future__ import annotations

import json
import logging
import time
from dataclasses import replace
from pathlib import Path

from microbeam.errors import ConfigError, ParameterError
from microbeam.io import write_json_atomic
from microbeam.model.assembly import HubBeamModel
from microbeam.model.plant import Plant
from microbeam.model.spec import ModelSpec
from microbeam.progress import progress_bar
from microbeam.resultset import begin_result_set, finish_result_set
from microbeam.study.designs import build_design, measure_design
from microbeam.study.spec import StudySpec

__all__ = ["STAGES_DIR", "STUDY_MARKERS", "run_study", "stage_path"]

STAGES_DIR = "stages"
#: Files of a study's folder that say "complete" to a person (removed when a new run starts).
STUDY_MARKERS = ("study.json", "report.html")

log = logging.getLogger(__name__)


def stage_path(out: Path, name: str) -> Path:
    """Where stage ``name`` of a study in ``out`` is stored.

    Parameters
    ----------
    out : Path
        The study's directory.
    name : str
        The stage (``tune``, ``designs``, ``measure-<design>``).

    Returns
    -------
    Path
        ``out/stages/<name>.json``.
    """
    return Path(out) / STAGES_DIR / f"{name}.json"


def _load(out: Path, name: str, spec: StudySpec) -> dict | None:
    p = stage_path(out, name)
    if not p.is_file():
        return None
    try:
        rec = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None  # written atomically, so a bad file is foreign: recompute it
    if rec.get("study_hash") != spec.hash:
        raise ConfigError(
            f"{p} belongs to another study (hash {str(rec.get('study_hash'))[:12]}, this one "
            f"{spec.hash[:12]}); use a new --out directory, or pass --restart to discard it.")
    return rec["result"]


def _tune(spec: StudySpec) -> dict:
    from microbeam.control.tune.objective import TuneObjective
    from microbeam.control.tune.search import tune

    hw = spec.hardware
    obj = TuneObjective(max_peak_torque=spec.torque_budget, initial_deflection=spec.initial_deflection,
                        sample_rate_hz=hw.rate_hz, delay_samples=hw.delay, max_sample_rate=hw.rate_hz,
                        min_disk_margin=spec.min_disk_margin, min_delay_margin=spec.min_delay_margin)
    r = tune(spec.uncertainty, device=spec.device, objective=obj, plant=spec.plant, seed=spec.seed,
             restarts=spec.restarts, maxiter=spec.maxiter, confirm=False, compare_defaults=False,
             proof=True, proof_boxes=spec.proof_boxes)
    s = r.search
    return {"gains": r.gains.to_dict(), "converged": bool(s["converged"]), "optimality": s["optimality"],
            "feasible": bool(r.feasible), "constraints": r.constraints, "proof": r.proof,
            "restart_values": s["restart_values"], "bounds_active": s["bounds_active"],
            "continuous_worst_case_decay_rate_1_s": r.certificate.worst_case_decay_rate,
            "evaluations": r.evaluations, "seconds": r.seconds}


def _designs(spec: StudySpec, plant: Plant, model: HubBeamModel, tuned) -> dict:
    from microbeam.control.budget import lqr_at_peak_torque
    from microbeam.control.gains import DEFAULT_GAINS
    from microbeam.control.robust import design_robust_feedback
    from microbeam.control.tune.search import default_design

    out: dict = {}
    if "paper" in spec.designs:
        out["paper"] = ({"gains": DEFAULT_GAINS.to_dict()} if default_design(model) is not None
                        else {"skipped": "the paper's default gains violate eq. (26) on this device"})
    starts = {"tuned": tuned}
    if "lqr" in spec.designs or "robust" in spec.designs:
        try:
            lqr = lqr_at_peak_torque(plant, spec.torque_budget, model=model,
                                     initial_deflection=spec.initial_deflection)
            starts = {"lqr": lqr, **starts}
            record = {"input_weight": float(lqr.input_weight)}
        except ParameterError as exc:  # no LQR weight meets the budget: said, not fatal
            record = {"skipped": str(exc)}
        if "lqr" in spec.designs:
            out["lqr"] = record
    if "robust" in spec.designs:
        budget = replace(spec.hardware, tau_max=spec.torque_budget)
        rd = design_robust_feedback(plant, model, spec.uncertainty, budget, starts,
                                    initial_deflection=spec.initial_deflection)
        out["robust"] = rd.to_dict()
    return out


def run_study(spec: StudySpec, out: str | Path, *, progress: bool = False) -> dict:
    """Run (or continue) a study and write ``study.json`` and ``report.html`` in ``out``.

    Parameters
    ----------
    spec : StudySpec
        The study (:func:`~microbeam.study.spec.load_study`).
    out : str or Path
        Output directory (created; stages already in it for the same study are reused).
    progress : bool
        Show a progress bar on stderr.

    Returns
    -------
    dict
        The contents of ``study.json``.
    """
    from microbeam.study.summary import summarise, write_outputs

    out = Path(out)
    t0 = time.perf_counter()
    for f in begin_result_set(out, STUDY_MARKERS):  # from here on `out` is visibly incomplete
        log.warning("removed %s, a temporary file left by a killed write", f)
    plant = Plant.from_device(spec.device, spec.plant)
    model = HubBeamModel.from_device(spec.device, ModelSpec(1, spec.plant.theory))
    stages: dict = {}
    names = ["tune", "designs", *[f"measure-{d}" for d in spec.designs]]
    done = [n for n in names if stage_path(out, n).is_file()]
    records: dict = {}
    try:
        with progress_bar(progress, len(names), "study", completed=len(done)) as advance:
            for name in names:
                t = time.perf_counter()
                rec = _load(out, name, spec)
                resumed = rec is not None
                if rec is None:
                    if name == "tune":
                        rec = _tune(spec)
                    elif name == "designs":
                        rec = _designs(spec, plant, model, build_design("tuned", records["tune"], model))
                    else:
                        kind = name.removeprefix("measure-")
                        src = records["tune"] if kind == "tuned" else records["designs"].get(kind, {})
                        rec = ({"skipped": src["skipped"]} if "skipped" in src
                               else measure_design(spec, plant, build_design(kind, src, model),
                                                   dataset=out / f"confirmation-{kind}.nc"))
                    stage_path(out, name).parent.mkdir(parents=True, exist_ok=True)
                    write_json_atomic({"study_hash": spec.hash, "stage": name, "result": rec},
                                      stage_path(out, name))
                    advance(1)
                records[name] = rec
                stages[name] = {"seconds": time.perf_counter() - t, "resumed": resumed}
    except KeyboardInterrupt as exc:
        kept = [n for n in names if stage_path(out, n).is_file()]
        exc.kept = (f"kept the finished stages {', '.join(kept) or '(none)'} in {out / STAGES_DIR}; run the "
                    f"same command again to continue")
        raise
    study = summarise(spec, plant, model, records, stages, seconds=time.perf_counter() - t0)
    write_outputs(study, spec, plant, model, records, out)
    finish_result_set(out, [out / f for f in study["files"]], kind="study")
    return study

