"""The rigorous proof of a tuned design over its set (docs/tuning.md, "What is proved"; docs/theory/proof.md).

:func:`prove_design` runs the branch and bound of :func:`microbeam.certify.certify` on the final
design of :func:`~microbeam.control.tune.search.tune`: the linearised closed loop (eqs. 4, 15) of
the plant the tuning certificate ran on (all its modes), over every point of the certified set
(eq. 28). It proves the continuous loop Hurwitz and, when the objective has a sample-rate budget
(``max_sample_rate`` with ``delay_samples``), the exact zero-order-hold loop at that rate with its
computation delay Schur. A search that spends its budget of sub-boxes (``max_boxes``) before it
ends is reported ``undecided`` with the relative volume it left, never as proved.
"""

from __future__ import annotations

import time

from microbeam.closed_loop import Controller
from microbeam.control.tune.objective import TuneObjective
from microbeam.control.tune.uncertainty import UncertaintySet
from microbeam.errors import ParameterError
from microbeam.model.plant import Plant

__all__ = ["DEFAULT_PROOF_BOXES", "check_proof_boxes", "combine_verdicts", "proof_line", "prove_design"]

#: Default budget of sub-boxes of each loop proved by ``tune`` (the paper's default gains need 47
#: on ``length=-0.07:0.5``; the tuned design of ``benchmarks/bench_tune.py`` on ``length=-0.1:0.1``
#: 177, in about 1 s).
DEFAULT_PROOF_BOXES = 256


def combine_verdicts(verdicts: list[str]) -> str:
    """The verdict of several loops: a counterexample in one refutes, an undecided one leaves undecided.

    Parameters
    ----------
    verdicts : list of str
        Verdicts of :data:`microbeam.certify.VERDICTS`.

    Returns
    -------
    str
        ``"counterexample"`` if any, else ``"undecided"`` if any, else ``"proved"``.
    """
    for v in ("counterexample", "undecided"):
        if v in verdicts:
            return v
    return "proved"


def check_proof_boxes(max_boxes) -> int:
    """``max_boxes`` checked: a whole number >= 1 (``proof_boxes`` of ``tune``, ``--proof-boxes``).

    Parameters
    ----------
    max_boxes : int
        Budget of sub-boxes of each loop.

    Returns
    -------
    int
        The budget.
    """
    if isinstance(max_boxes, bool) or not isinstance(max_boxes, int) or max_boxes < 1:
        raise ParameterError(f"proof_boxes (--proof-boxes) = {max_boxes!r} must be a whole number >= 1 "
                             f"(sub-boxes of the proof of each loop).")
    return max_boxes


def _loop(cert, loop: str, sample_rate_hz: float | None, delay_s: float | None) -> dict:
    """One loop's proof without its leaves (the undecided ones are kept: the budget left them)."""
    return {
        "loop": loop,
        "verdict": cert.verdict,
        "sample_rate_hz": sample_rate_hz,
        "delay_s": delay_s,
        "counterexample": cert.counterexample,
        "undecided_volume": cert.undecided_volume,
        "undecided_boxes": [{"lo": list(b.lo), "hi": list(b.hi)} for b in cert.boxes
                            if b.verdict == "undecided"],
        "sub_boxes": cert.evaluations,
        "seconds": cert.seconds,
    }


def prove_design(plant: Plant, controller: Controller, uncertainty: UncertaintySet,
                 objective: TuneObjective, *, max_boxes: int = DEFAULT_PROOF_BOXES) -> dict:
    """Prove the design stable on every point of the set, or refute it (the ``proof`` of ``tune``).

    Parameters
    ----------
    plant : Plant
        The nominal plant of the tuning certificate (its modes, kinetics and nonlinearity,
        linearised about the set point).
    controller : Controller
        The tuned design (its floating-point SI gains).
    uncertainty : UncertaintySet
        The certified set of relative changes (eq. 28).
    objective : TuneObjective
        The continuous loop is always proved; the sampled loop too, with the delay
        ``delay_samples / rate`` [s], at ``sample_rate_hz`` (the rate the design runs at) or else at
        ``max_sample_rate`` when given.
    max_boxes : int
        Most sub-boxes enclosed for each loop (>= 1); what is left is undecided.

    Returns
    -------
    dict
        ``verdict`` (proved, counterexample or undecided over all the loops), ``loops`` (one
        entry per loop: verdict, counterexample point, undecided sub-boxes and relative volume,
        sub-boxes enclosed, seconds), ``model`` (what the proof holds for), ``max_boxes`` and
        ``seconds`` [s].
    """
    from microbeam.certify import certify  # certify imports control.tune.uncertainty: served on use

    check_proof_boxes(max_boxes)
    t0 = time.perf_counter()
    runs = [("continuous", None, None)]
    if objective.sample_rate_hz is not None:  # the loop it will drive
        rate = float(objective.sample_rate_hz)
        runs.append(("sampled", rate, float(objective.delay_samples) / rate))
    elif objective.max_sample_rate is not None:
        rate = float(objective.max_sample_rate)
        runs.append(("sampled", rate, float(objective.delay_samples) / rate))
    loops = []
    for loop, rate, delay in runs:
        cert = certify(plant, controller, uncertainty, sample_rate_hz=rate, delay_s=delay or 0.0,
                       max_boxes=max_boxes)
        loops.append(_loop(cert, loop, rate, delay))
    m = plant.model
    model = {
        "n_modes": plant.n_modes,
        "kinetics": m.kinetics,
        "nonlinearity": m.nonlinearity,
        "linearised": True,
        "loops": [lp["loop"] for lp in loops],
        "set": uncertainty.to_dict(),
        "statement": "every eigenvalue of the linearised closed loop has Re < 0 (continuous) or "
                     "|z| < 1 (sampled, exact ZOH with the delay) at every point of the set, for the "
                     f"{plant.n_modes}-mode model; modes beyond it, saturation and noise are not in it",
    }
    return {"verdict": combine_verdicts([lp["verdict"] for lp in loops]), "loops": loops, "model": model,
            "max_boxes": max_boxes, "seconds": time.perf_counter() - t0}


def proof_line(proof: dict) -> str:
    """One line of text: the verdict, the loops and model it holds for, the time spent.

    Parameters
    ----------
    proof : dict
        The output of :func:`prove_design`.

    Returns
    -------
    str
        E.g. ``"Proof: proved on every point of the set (continuous, 1-mode plant, linearised), 9
        sub-boxes, 0.12 s"``.
    """
    parts = []
    for lp in proof["loops"]:
        where = "continuous" if lp["sample_rate_hz"] is None else (
            f"sampled at {lp['sample_rate_hz']:g} Hz, delay {lp['delay_s']:g} s")
        text = f"{where}: {lp['verdict']}"
        if lp["counterexample"] is not None:
            text += " at " + ", ".join(f"{k} = {v:.6g}" for k, v in lp["counterexample"].items())
        elif lp["verdict"] == "undecided":
            text += (f" ({len(lp['undecided_boxes'])} sub-boxes, relative volume "
                     f"{lp['undecided_volume']:.3g}, budget {proof['max_boxes']} sub-boxes)")
        parts.append(text)
    head = {"proved": "proved on every point of the set", "counterexample": "REFUTED (counterexample)",
            "undecided": "undecided (not proved)"}[proof["verdict"]]
    model = proof["model"]
    return (f"Proof: {head} for the {model['n_modes']}-mode plant, linearised; " + "; ".join(parts)
            + f"; {sum(lp['sub_boxes'] for lp in proof['loops'])} sub-boxes, {proof['seconds']:.2f} s")
