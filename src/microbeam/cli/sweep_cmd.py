"""The ``microbeam sweep`` command (batched sweeps into a resumable Zarr store)."""

from __future__ import annotations

import shlex
from pathlib import Path
from typing import Annotated

import typer

from microbeam.cli.checks import count_option
from microbeam.cli.common import (
    CliExitError,
    FigureOpt,
    JsonOpt,
    output_dir,
    output_figure,
    print_json,
    say,
    write_figure,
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
    spec: Annotated[Path, typer.Argument(help="Sweep spec (TOML, see docs/sweeps.md); or, with --plot and "
                                              "no --store, an existing store to draw.", metavar="SPEC")],
    store: Annotated[Path | None, typer.Option("--store", help="Zarr store to write (e.g. results.zarr).")]
    = None,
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
    plot: FigureOpt = None,
    plot_output: Annotated[str, typer.Option(
        "--plot-output", help="Output --plot draws over the first varied dimensions: a scalar output of the "
                              "store (tip_peak, settling_time, tau_peak, energy_ratio, ...).")] = "tip_peak",
    as_json: JsonOpt = False,
) -> None:
    """Integrate a grid or random sweep of closed loops into a resumable Zarr store.

    Ctrl-C keeps every committed chunk and exits with status 130; rerun with --resume to go on.
    --plot draws the store's status counts and --plot-output over the first one or two varied
    dimensions; `microbeam sweep STORE --plot fig.png` draws an existing store without computing.
    """
    from microbeam.figures.sweep import check_sweep_output
    from microbeam.sweep.runner import SweepInterrupted, run_sweep
    from microbeam.sweep.spec.reader import load_spec

    output_figure(plot)
    if store is None:
        _plot_only(spec, plot, plot_output, as_json,
                   resume or workers is not None or scheduler is not None or cluster is not None
                   or device is not None)
        return
    output_dir(store, "--store", "a Zarr store (a directory)")
    sp = load_spec(spec)
    if device is not None:
        sp = sp.with_device(device)
    if plot is not None:
        check_sweep_output(sp, plot_output, "--plot-output")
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
    written = {} if plot is None else {"plot": write_figure(report.plot(plot_output), plot)}
    if as_json:
        print_json({**report.to_dict(), **written})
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
    if plot is not None:
        say(f"wrote {plot}")


def _plot_only(path: Path, plot: Path | None, output: str, as_json: bool, run_flags: bool) -> None:
    """``microbeam sweep STORE --plot FIG``: draw an existing store, computing nothing."""
    if plot is None or not path.is_dir() or run_flags:
        raise CliExitError(2, "error: Missing option '--store' (the Zarr store to write, e.g. --store "
                              "results.zarr); without --store, SPEC must be an existing store and only "
                              "--plot, --plot-output and --json apply (microbeam sweep results.zarr --plot "
                              "fig.png).")
    from microbeam.figures.sweep import check_sweep_output, plot_sweep_store
    from microbeam.sweep.store import SweepStore

    st = SweepStore.open(path)
    check_sweep_output(st.spec, output, "--plot-output")
    written = write_figure(plot_sweep_store(path, output), plot)
    summary = {"store": str(path), "complete": st.complete, "n_samples": st.spec.n_samples,
               "pending_chunks": len(st.pending_chunks()), "plot": written}
    if as_json:
        print_json(summary)
        return
    state = "complete" if st.complete else "incomplete"
    say(("sweep", "bold"), f" {path}: drew {output} of the store ({state}, {st.spec.n_samples} samples); "
        f"wrote {plot}", soft_wrap=True)
