"""One-command reproduction of section 5 of the paper (Figures 2, 3 and 4) with a claims summary.

For the Table 1 device (one mode, ``paper`` theory with l = 0), the default
gains :data:`~microbeam.control.gains.DEFAULT_GAINS` and the paper's initial
condition (q_f = 1e-7 m, everything else zero, :func:`~microbeam.simulate.initial_state`):

* Figure 2: no damping injection (omegabar = 0): the shaped energy is constant
  and the equilibrium is a centre with two frequencies, so the trajectory stays on the
  invariant set of constant E-hat and its phase plane of q_f is a band of nested ellipses
  (two-frequency motion), not a closed orbit;
* Figure 3: damping injected: vibration and energy decay to zero, stable focus;
* Figure 4: fixed gains, beam-length error l~ applied to the plant only as a
  relative change of L: l~ = -0.06, -0.07, -0.09.

Compute first, write second: :func:`run_reproduction` runs the simulations and evaluates
every claim of section 5 (a :class:`Reproduction`), :func:`write_reproduction` draws the
figures and writes the datasets and ``summary.json``; :func:`reproduce` does both. Each
claim carries the quantity that tests it, its value in this run, whether it holds and its
``basis``: claims that hold because the default gains were calibrated on them (Figure 4's
stability pattern and critical l~) or by construction of the matched loop are marked so,
apart from the independent outcomes.
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import xarray as xr

from microbeam import __version__
from microbeam.control.gains import DEFAULT_GAINS, Gains
from microbeam.control.lagrangian import design_controlled_lagrangian
from microbeam.docstrings import filldoc
from microbeam.integrate.options import SolverOptions
from microbeam.io import make_dirs_durable, to_jsonable, write_json_atomic, write_netcdf_atomic
from microbeam.model.assembly import HubBeamModel
from microbeam.model.plant import Plant
from microbeam.model.spec import ModelSpec
from microbeam.paper.claims import figure2_run, figure3_run, figure4_claims, figure4_run
from microbeam.paper.measures import envelope_rate
from microbeam.progress import progress_bar
from microbeam.report.reproduction import write_report
from microbeam.resultset import begin_result_set, finish_result_set
from microbeam.simulate import initial_state

__all__ = [
    "BASES",
    "FIG4_LENGTH_ERRORS",
    "REPRODUCTION_MARKERS",
    "ReproduceSettings",
    "Reproduction",
    "envelope_rate",
    "main_summary_lines",
    "reproduce",
    "reproduction_figures",
    "reproduction_file_names",
    "run_reproduction",
    "write_reproduction",
]

#: Beam-length errors of Figure 4 (relative changes of L, plant only).
FIG4_LENGTH_ERRORS = (-0.06, -0.07, -0.09)

#: How a claim's verdict relates to the choices of the reproduction (``basis`` of a claim).
log = logging.getLogger(__name__)
#: Files of a reproduction that a person reads as "the run finished": removed before a new run
#: writes anything, written last (with ``MANIFEST.json``, :mod:`microbeam.resultset`).
REPRODUCTION_MARKERS = ("summary.json", "report.html")

BASES = {
    "independent": "an outcome of this run that no choice of the reproduction forces",
    "calibrated": "holds because DEFAULT_GAINS were calibrated on it (docs/gains.md); a consistency "
                  "check of the calibration, not independent evidence for the paper",
    "by-construction": "true by construction of the matched closed loop; a consistency check of the code",
}


@dataclass(frozen=True)
class ReproduceSettings:
    """Horizons and tolerances of the reproduction (SI horizons, nondimensional tolerances)."""

    q_f0: float = 1e-7
    t_fig2: float = 1.0e-3
    t_fig3: float = 3.0e-3
    t_fig4: float = 8.0e-3
    rtol: float = 1e-10
    atol: float = 1e-12
    n_save: int = 4001

    @property
    def options(self) -> SolverOptions:
        """The solver options of every run: the defaults with :attr:`rtol` and :attr:`atol`."""
        return SolverOptions.resolve(None, rtol=self.rtol, atol=self.atol)


@dataclass(frozen=True, eq=False)
class Reproduction:
    """Everything a reproduction computed (see :func:`run_reproduction`).

    Attributes
    ----------
    datasets : dict of str to xarray.Dataset
        The simulations, by file stem (``figure2``, ``figure3``, ``figure4_-0.06``, ...).
    fig4_labels : tuple of str
        Row labels of Figure 4.
    claims : tuple of dict
        Every claim with ``figure``, ``claim``, ``quantity``, ``value``, ``holds``, ``basis``.
    gains : Gains
        Gains of Figures 3 and 4 (Figure 2 uses omegabar = 0).
    model : HubBeamModel
        The design model (the paper's one-mode model).
    settings : ReproduceSettings
        Horizons and tolerances.
    seconds : float
        Wall time of the computation [s].
    plant : Plant or None
        The plant the claims were judged on (None: the design model itself).
    """

    datasets: dict[str, xr.Dataset]
    fig4_labels: tuple[str, ...]
    claims: tuple[dict, ...]
    gains: Gains
    model: HubBeamModel
    settings: ReproduceSettings
    seconds: float = 0.0
    plant: Plant | None = None

    def summary(self, files: list[str] | None = None) -> dict:
        """The content of ``summary.json``.

        Parameters
        ----------
        files : list of str, optional
            The files written (by :func:`write_reproduction`).

        Returns
        -------
        dict
            Claims, their bases, gains, device, settings, files, run time and version.
        """
        s = self.settings
        plant = self.plant or Plant.from_model(self.model)
        return {
            "claims": list(self.claims),
            "all_hold": all(c["holds"] for c in self.claims),
            "all_independent_hold": all(c["holds"] for c in self.claims if c["basis"] == "independent"),
            "bases": BASES,
            "gains": self.gains.to_dict(),
            "gains_si": self.gains.to_si(self.model).to_dict(),
            "device": self.model.device.to_dict(),
            "theory": self.model.theory,
            "plant": {"kinetics": plant.model.kinetics, "nonlinearity": plant.model.nonlinearity,
                      "n_modes": plant.n_modes},
            "initial_condition": {"q_f_m": s.q_f0, "q_theta_rad": 0.0, "velocities": 0.0,
                                  "note": "the paper's 'q_f = 1e-7 um' read as 1e-7 m (docs/model.md)"},
            "settings": asdict(s),
            "files": list(files or []),
            "elapsed_s": self.seconds,
            "microbeam_version": __version__,
        }


@filldoc
def run_reproduction(*, settings: ReproduceSettings | None = None, gains: Gains = DEFAULT_GAINS,
                     progress: bool = False, kinetics: str = "paper",
                     nonlinearity: str = "stretching") -> Reproduction:
    """Run the simulations of Figures 2–4 and evaluate every claim of section 5 (no files written).

    The controller is designed on the paper's one-mode model (eqs. 1–4); the claims are judged on
    the one-mode Table-1 plant with ``kinetics`` and ``nonlinearity`` (the paper's own plant by
    default; docs/high_fidelity.md).

    Parameters
    ----------
    {settings}
    {reproduce_gains}
    {progress}
    kinetics : str
        Kinetic energy of the plant: ``paper`` (eq. 2), ``conventional`` or ``full``.
    nonlinearity : str
        Cubic of the plant: ``stretching`` (eq. 1), ``inextensible`` or ``linear``.

    Returns
    -------
    Reproduction
        Datasets, Figure 4 labels and claims.
    """
    s = settings or ReproduceSettings()
    model = HubBeamModel.from_device()
    plant = Plant.from_device(model.device, ModelSpec(1, model.theory, kinetics=kinetics,
                                                      nonlinearity=nonlinearity))
    x0 = initial_state(plant, q_f=s.q_f0)
    start = time.perf_counter()
    datasets: dict[str, xr.Dataset] = {}
    claims: list[dict] = []
    labels: list[str] = []
    with progress_bar(progress, 4 + len(FIG4_LENGTH_ERRORS), "reproducing section 5") as advance:
        datasets["figure2"], c = figure2_run(model, plant, x0, gains, s)
        claims += c
        advance(1)
        ctrl = design_controlled_lagrangian(model, gains)
        datasets["figure3"], c = figure3_run(plant, x0, ctrl, s)
        claims += c
        advance(1)
        for dl in FIG4_LENGTH_ERRORS:
            ds, label, claim = figure4_run(model, plant, x0, ctrl, dl, s)
            datasets[f"figure4_{dl:+.2f}"] = ds
            labels.append(label)
            claims.append(claim)
            advance(1)
        claims += figure4_claims(model, ctrl, gains, plant=plant)
        advance(2)
    return Reproduction(datasets=datasets, fig4_labels=tuple(labels), claims=tuple(claims), gains=gains,
                        model=model, settings=s, seconds=time.perf_counter() - start, plant=plant)


def write_reproduction(result: Reproduction, out: str | Path, *,
                       on_write: Callable[[str], object] | None = None) -> dict:
    """Draw the figures; write them, the datasets, ``summary.json`` and ``report.html`` into ``out``.

    The directory is an all-or-nothing result set (:mod:`microbeam.resultset`): the previous
    ``MANIFEST.json``, ``summary.json`` and ``report.html`` are removed first, ``MANIFEST.json``
    (SHA-256 of every file) is written last, so a killed run never leaves a set that
    :func:`~microbeam.resultset.check_result_set` takes for complete; stale temporaries of
    killed writes are removed and logged. Every file is written atomically and durably; ``report.html`` is
    :func:`microbeam.report.reproduction.write_report`. Figures 2 and 3 share their units, as do the rows of
    Figure 4; the datasets are named after their figure and, for Figure 4, the signed length
    error (``figure4_-0.06.nc``).

    Parameters
    ----------
    result : Reproduction
        The result of :func:`run_reproduction`.
    out : str or Path
        Output directory (created).
    on_write : callable, optional
        Called with each file's path once it is complete (the CLI reports them on Ctrl-C).

    Returns
    -------
    dict
        The summary written to ``summary.json`` (with the list of files).
    """
    from microbeam.figures import save_figure

    out = Path(out)
    make_dirs_durable(out)
    stale = begin_result_set(out, REPRODUCTION_MARKERS)  # from here on `out` is visibly incomplete
    for f in stale:
        log.warning("removed %s, a temporary file left by a killed write", f)
    files: list[str] = []

    def done(paths: list[str]) -> None:
        for f in paths:
            files.append(str(f))
            if on_write is not None:
                on_write(str(f))

    for stem, fig in reproduction_figures(result).items():
        for fmt in ("png", "pdf"):  # each file reported once complete (an interrupt lists it)
            done(save_figure(fig, out / stem, formats=(fmt,)))
    for stem, ds in result.datasets.items():
        write_netcdf_atomic(ds, out / f"{stem}.nc")  # figure4_-0.06.nc: the sign is kept
        done([str(out / f"{stem}.nc")])
    summary = result.summary([*files, str(out / "report.html")])
    write_json_atomic(summary, out / "summary.json")
    if on_write is not None:
        on_write(str(out / "summary.json"))
    write_report(summary, out / "report.html")
    if on_write is not None:
        on_write(str(out / "report.html"))
    finish_result_set(out, [*files, out / "summary.json", out / "report.html"], kind="reproduce")
    return summary


def reproduction_file_names() -> list[str]:
    """The names of every file :func:`write_reproduction` writes into its directory (checked before work).

    Returns
    -------
    list of str
        Figures (``.png``, ``.pdf``), datasets (``.nc``), ``summary.json``, ``report.html`` and
        ``MANIFEST.json``.
    """
    from microbeam.resultset import MANIFEST

    figures = [f"figure{k}.{ext}" for k in (2, 3, 4) for ext in ("png", "pdf")]
    datasets = ["figure2.nc", "figure3.nc", *(f"figure4_{dl:+.2f}.nc" for dl in FIG4_LENGTH_ERRORS)]
    return [*figures, *datasets, *REPRODUCTION_MARKERS, MANIFEST]


def reproduction_figures(result: Reproduction) -> dict:
    """Figures 2, 3 and 4 of a reproduction (Figures 2 and 3 in shared units; Figure 4's title
    names the fixed gains).

    Parameters
    ----------
    result : Reproduction
        The result of :func:`run_reproduction`.

    Returns
    -------
    dict of str to matplotlib.figure.Figure
        ``figure2``, ``figure3``, ``figure4``.
    """
    from microbeam.figures import plant_label, plot_figure4, plot_response, response_units

    g2 = result.gains.replace(omegabar=0.0)
    label = plant_label(result.plant.model if result.plant is not None else result.model)
    on = f"\n{label}" if label else ""
    units = response_units([result.datasets["figure2"], result.datasets["figure3"]])
    fig4 = [result.datasets[f"figure4_{dl:+.2f}"] for dl in FIG4_LENGTH_ERRORS]
    return {
        "figure2": plot_response(result.datasets["figure2"], units=units,
                                 title=f"Figure 2: CL control without damping injection ({g2}){on}"),
        "figure3": plot_response(result.datasets["figure3"], units=units, log_energy=True,
                                 title=f"Figure 3: CL control with damping injection ({result.gains}){on}"),
        "figure4": plot_figure4(fig4, list(result.fig4_labels),
                                title=f"Figure 4: fixed gains ({result.gains}), beam-length error on the "
                                      f"plant only{on}"),
    }


@filldoc
def reproduce(out: str | Path = "out", *, settings: ReproduceSettings | None = None,
              gains: Gains = DEFAULT_GAINS, progress: bool = True,
              on_write: Callable[[str], object] | None = None, kinetics: str = "paper",
              nonlinearity: str = "stretching") -> dict:
    """Reproduce Figures 2–4 and write figures, datasets and ``summary.json`` into ``out``.

    Parameters
    ----------
    out : str or Path
        Output directory (created). Files are written atomically.
    {settings}
    {reproduce_gains}
    {progress}
    on_write : callable, optional
        Called with each file's path once it is complete.
    kinetics, nonlinearity : str
        The plant the claims are judged on (:func:`run_reproduction`).

    Returns
    -------
    dict
        The summary written to ``summary.json``.
    """
    result = run_reproduction(settings=settings, gains=gains, progress=progress, kinetics=kinetics,
                              nonlinearity=nonlinearity)
    return write_reproduction(result, out, on_write=on_write)


def _rounded(obj):
    """Floats to 6 significant digits (text output; summary.json keeps full precision)."""
    if isinstance(obj, dict):
        return {k: _rounded(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_rounded(v) for v in obj]
    if isinstance(obj, float):
        return float(f"{obj:.6g}")
    return obj


def main_summary_lines(summary: dict) -> list[str]:
    """Human-readable lines of a summary (for the CLI).

    Parameters
    ----------
    summary : dict
        The result of :func:`reproduce`.

    Returns
    -------
    list of str
        One line per claim.
    """
    lines = []
    for c in summary["claims"]:
        mark = "holds" if c["holds"] else "DOES NOT HOLD"
        basis = "" if c["basis"] == "independent" else f" [{c['basis']}]"
        lines.append(f"Fig. {c['figure']}: {c['claim']} -- {c['quantity']} = "
                     f"{json.dumps(_rounded(to_jsonable(c['value'])))} -> {mark}{basis}")
    return lines
