"""The ``microbeam sweep`` command (batched sweeps into a resumable Zarr store)."""

from __future__ import annotations

import shlex
from pathlib import Path
from typing import Annotated

import typer

from microbeam.cli.checks import count_option
from microbeam.cli.common import (
    JsonOpt,
    output_dir,
    print_json,
    say,
)
from microbeam.errors import Interrupted, ParameterError

__all__ = ["resume_command", "sweep_cmd"]


def resume_command(spec: Path, store: Path, device: str | None = None) -> str:
    """The command that resumes a sweep, shell-quoted (a spec path with a space pastes as one word)."""
    words = ["microbeam", "sweep", str(spec), "--store", str(store), "--resume"]
    if device is not None:
        words += ["--device", device]
    return shlex.join(words)


def _require_gpu(what: str) -> None:
    """Refuse a GPU sweep on a machine without a CUDA GPU before the store is created (it was left empty)."""
    from microbeam.integrate.gpu import gpu_available

    if not gpu_available():
        raise ParameterError(
            f"{what} needs a CUDA GPU, but none is available here (numba.cuda.is_available() is False); "
            f"nothing was created. Run on a machine with an NVIDIA GPU (pip install -e .[gpu]), set "
            f"NUMBA_ENABLE_CUDASIM=1 for the simulator (slow), or use --device cpu."
        )


def sweep_cmd(
    spec: Annotated[Path, typer.Argument(help="Sweep spec (TOML, see docs/sweeps.md).", metavar="SPEC")],
    store: Annotated[Path, typer.Option("--store", help="Zarr store to write (e.g. results.zarr).")],
    resume: Annotated[
        bool, typer.Option("--resume", help="Continue an existing store: check it (damaged chunks are "
                                            "recomputed), then compute only its pending chunks.")
    ] = False,
    workers: Annotated[
        int | None, count_option("--workers", "Numba threads of the in-process runner.")
    ] = None,
    scheduler: Annotated[
        str | None, typer.Option("--scheduler", help="Address of a running Dask scheduler (tcp://host:8786).")
    ] = None,
    cluster: Annotated[
        str | None,
        typer.Option("--cluster", help="local:N starts a Dask LocalCluster of N worker processes."),
    ] = None,
    progress: Annotated[
        bool, typer.Option("--progress/--no-progress", help="Progress bar on stderr (terminals only).")
    ] = True,
    device: Annotated[
        str | None, typer.Option("--device", help="cpu or gpu: where to integrate (default: the spec's).")
    ] = None,
    as_json: JsonOpt = False,
) -> None:
    """Integrate a grid or random sweep of closed loops into a resumable Zarr store.

    Ctrl-C keeps every committed chunk and exits with status 130; rerun with --resume to go on.
    """
    from microbeam.sweep.runner import SweepInterrupted, run_sweep
    from microbeam.sweep.spec.reader import load_spec

    output_dir(store, "--store", "a Zarr store (a directory)")
    sp = load_spec(spec)
    if device is not None:
        sp = sp.with_device(device)
    if sp.device == "gpu" and scheduler is None:  # workers of a running scheduler may have the GPU
        _require_gpu("--device gpu" if device is not None else f"{spec}: solver.device = 'gpu'")
    try:
        report = run_sweep(
            sp, store, resume=resume, workers=workers, cluster=cluster, scheduler=scheduler, progress=progress
        )
    except SweepInterrupted as exc:
        raise Interrupted(f"{exc.committed} of {exc.n_chunks} chunks ({exc.samples_committed} of "
                          f"{exc.n_samples} samples) are committed in {str(store)!r}; resume with: "
                          f"{resume_command(spec, store, device)}") from None
    if as_json:
        print_json(report.to_dict())
        return
    for r in report.repairs:
        say(f"repaired: {r.line()}.", soft_wrap=True)
    rate = report.samples_per_second
    say(
        ("sweep", "bold"),
        f" {report.store}: {report.n_samples} samples in {report.n_chunks} chunks "
        f"(spec {report.spec_hash[:12]}, {report.runner}); computed {report.chunks_computed} chunk(s) "
        f"= {report.samples_computed} samples in {report.seconds:.2f} s"
        + (f" ({rate:,.0f} samples/s)" if report.samples_computed else "")
        + f", {report.chunks_skipped} already committed; "
        + ("complete." if report.complete else "incomplete: rerun with --resume."),
        soft_wrap=True,
    )
    if report.status_counts:
        say("status: " + ", ".join(f"{k} {v}" for k, v in sorted(report.status_counts.items())))
