"""The ``microbeam study`` command: device + uncertainty + hardware in, a design one could build out.

It validates the study file and the output directory before any work, runs
:func:`microbeam.study.run.run_study` (resumable: a second call with the same file continues from
the stages already in ``--out``) and prints the verdict. Exit status (docs/cli.md): 0 the tuned
design is certified on the sampled truth plant over the whole set (proved in ball arithmetic),
within the torque limit and the hardware constraints, and its saturated nonlinear run converged;
3 it is not (unstable somewhere in the set, a counterexample, a violated constraint); 4 not
settled (proof undecided, or the saturated run did not converge); 130 interrupted, saying which
stages were kept.
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape

from microbeam.cli.common import CliExitError, JsonOpt, console, output_dir, print_json

__all__ = ["EXIT_NOT_CERTIFIED", "EXIT_NOT_SETTLED", "study_cmd", "study_exit_status"]

EXIT_NOT_CERTIFIED = 3
EXIT_NOT_SETTLED = 4


def study_exit_status(study: dict) -> tuple[int, str]:
    """Exit status and its reason for a finished study (module docstring).

    Parameters
    ----------
    study : dict
        The ``study.json`` contents.

    Returns
    -------
    tuple
        ``(status, reason)``; the reason is empty for 0.
    """
    proof = (study.get("proof") or {}).get("verdict")
    conf = study.get("confirmation") or {}
    violated = [k for k, c in (study["design"].get("constraints") or {}).items() if not c.get("holds")]
    if not study.get("stable_on_set") or proof == "counterexample":
        return EXIT_NOT_CERTIFIED, "the tuned design is not stable on the whole set (sampled truth plant)"
    if violated:
        return EXIT_NOT_CERTIFIED, f"the tuned design violates {', '.join(violated)}"
    if proof != "proved":
        return EXIT_NOT_SETTLED, f"the ball-arithmetic proof is {proof} (raise [design] proof_boxes)"
    if not conf.get("converged"):
        return EXIT_NOT_SETTLED, f"the saturated nonlinear run did not converge ({conf.get('reason')})"
    return 0, ""


def study_cmd(
    study_file: Annotated[Path, typer.Argument(help="The study file (TOML, docs/study.md).",
                                               show_default=False)],
    out: Annotated[Path, typer.Option("--out", help="Output directory (created; a second run of the same "
                                                    "study continues from the stages in it).")],
    restart: Annotated[bool, typer.Option("--restart", help="Discard the stages already in --out and start "
                                                            "again.")] = False,
    progress: Annotated[bool, typer.Option("--progress/--no-progress",
                                           help="Progress bar on stderr (terminals only).")] = True,
    as_json: JsonOpt = False,
) -> None:
    """Tune, certify and compare a controller for a device, its uncertainty and its hardware.

    The controlled-Lagrangian gains are tuned on the loop the hardware closes (the truth plant's
    modes, sampled at the hardware's rate with its delay, the peak torque within tau_max), proved
    stable over the whole uncertainty set in ball arithmetic, confirmed by saturated nonlinear
    runs, and compared at the same budget with the paper's gains, LQR and a robust static state
    feedback. Writes study.json, report.html, the figures and the confirmation datasets in --out.
    """
    from microbeam.study.run import STAGES_DIR, run_study
    from microbeam.study.spec import load_study

    spec = load_study(study_file)
    out = output_dir(out, "--out", "the study's files (a directory)")
    if restart and (out / STAGES_DIR).is_dir():
        shutil.rmtree(out / STAGES_DIR)
    study = run_study(spec, out, progress=progress and not as_json)
    code, reason = study_exit_status(study)
    if as_json:
        print_json(study)
    else:
        console.print(escape(study["verdict"]))
        for v in study["comparison"]["verdicts"]:
            console.print(" - " + escape(v))
        console.print(f"Report written to {escape(str(out / 'report.html'))}")
    if code:
        raise CliExitError(code, reason + f"; see {out / 'report.html'}.")
