"""One-command reproduction of section 5 of the paper (Figures 2, 3 and 4) with a claims summary.

For the Table 1 device (one mode, ``paper`` theory with l = 0), the default
gains :data:`~microbeam.control.gains.DEFAULT_GAINS` and the paper's initial
condition (q_f = 1e-7 m, everything else zero, :func:`~microbeam.simulate.initial_state`):

* Figure 2: no damping injection (omegabar = 0): the shaped energy is constant
  and the equilibrium is a centre;
* Figure 3: damping injected: vibration and energy decay to zero, stable focus;
* Figure 4: fixed gains, beam-length error l~ applied to the plant only as a
  relative change of L: l~ = -0.06, -0.07, -0.09.

Every claim of section 5 is listed in ``summary.json`` with the quantity that
tests it, its value in this run, whether it holds and its ``basis``: claims that
hold because the default gains were calibrated on them (Figure 4's stability
pattern and critical l~) or by construction of the matched loop are marked so,
apart from the independent outcomes.
"""

from __future__ import annotations

import itertools
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import xarray as xr

from microbeam import __version__
from microbeam.closed_loop import linearize
from microbeam.control.gains import DEFAULT_GAINS, Gains
from microbeam.control.lagrangian import design_controlled_lagrangian
from microbeam.io import to_jsonable, write_json_atomic, write_netcdf_atomic
from microbeam.model import HubBeamModel
from microbeam.plant import Plant
from microbeam.simulate import initial_state, simulate

__all__ = ["FIG4_LENGTH_ERRORS", "ReproduceSettings", "envelope_rate", "main_summary_lines", "reproduce"]

#: Beam-length errors of Figure 4 (relative changes of L, plant only).
FIG4_LENGTH_ERRORS = (-0.06, -0.07, -0.09)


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


def envelope_rate(ds: xr.Dataset, *, max_amplitude: float | None = None) -> float:
    """Exponential growth (> 0) or decay (< 0) rate of the q_f envelope [1/s].

    The record is cut into windows of about two periods of the dominant
    oscillation; the log of each window's peak |q_f| is fitted by a line over
    the second half of the record (after the transient of the faster modes),
    using only windows whose peak stays below ``max_amplitude`` (to stay in
    the linear regime when the response grows).

    Parameters
    ----------
    ds : xarray.Dataset
        A simulation result.
    max_amplitude : float, optional
        Largest peak [m] used in the fit.

    Returns
    -------
    float
        The fitted rate [1/s].
    """
    t = ds.time.values
    q = ds.q_f.isel(mode=0).values
    zero = np.flatnonzero(np.diff(np.signbit(q)))
    period = 2 * np.median(np.diff(t[zero])) if zero.size > 4 else (t[-1] - t[0]) / 20
    edges = np.arange(t[0], t[-1], 2 * period)
    idx = np.searchsorted(t, edges)
    peaks = np.array([np.abs(q[a:b]).max() for a, b in itertools.pairwise(idx) if b > a])
    centres = 0.5 * (edges[:-1] + edges[1:])[: peaks.size]
    keep = np.arange(peaks.size) >= peaks.size // 2
    if max_amplitude is not None:
        early = peaks < max_amplitude
        if early.sum() >= 4:
            keep = early & (np.arange(peaks.size) >= min(2, peaks.size - 1))
    slope = np.polyfit(centres[keep], np.log(peaks[keep]), 1)[0]
    return float(slope)


#: How a claim's verdict relates to the choices of the reproduction (``basis`` of a claim).
BASES = {
    "independent": "an outcome of this run that no choice of the reproduction forces",
    "calibrated": "holds because DEFAULT_GAINS were calibrated on it (docs/gains.md); a consistency "
                  "check of the calibration, not independent evidence for the paper",
    "by-construction": "true by construction of the matched closed loop; a consistency check of the code",
}


def _claim(figure: str, claim: str, quantity: str, value, holds: bool, basis: str = "independent") -> dict:
    return {"figure": figure, "claim": claim, "quantity": quantity, "value": value, "holds": bool(holds),
            "basis": basis}


def reproduce(out: str | Path = "out", *, settings: ReproduceSettings | None = None,
              gains: Gains = DEFAULT_GAINS, progress: bool = True) -> dict:
    """Reproduce Figures 2–4 and write figures, datasets and ``summary.json`` into ``out``.

    Parameters
    ----------
    out : str or Path
        Output directory (created). Files are written atomically.
    settings : ReproduceSettings, optional
        Horizons and tolerances.
    gains : Gains
        Gains of Figures 3 and 4 (Figure 2 uses them with omegabar = 0).
    progress : bool
        Show a progress bar.

    Returns
    -------
    dict
        The summary written to ``summary.json``.
    """
    from rich.progress import Progress

    from microbeam.figures import plot_figure4, plot_response, save_figure
    from microbeam.robustness import critical_lower_length, critical_perturbations

    s = settings or ReproduceSettings()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    model = HubBeamModel.from_device()
    plant = Plant.from_model(model)
    x0 = initial_state(plant, q_f=s.q_f0)
    claims: list[dict] = []
    files: list[str] = []
    start = time.perf_counter()
    steps = 5 + len(FIG4_LENGTH_ERRORS)
    with Progress(disable=not progress, transient=True) as bar:
        task = bar.add_task("reproducing section 5", total=steps)

        # Figure 2: no damping injection ------------------------------------------------
        g2 = gains.replace(omegabar=0.0)
        c2 = design_controlled_lagrangian(model, g2)
        ds2 = simulate(plant, c2, x0, s.t_fig2, rtol=s.rtol, atol=s.atol, n_save=s.n_save)
        e = ds2.energy.values
        drift = float(np.max(np.abs(e - e[0])) / e[0])
        ev2 = linearize(plant, c2).eigenvalues
        centre = float(np.max(np.abs(ev2.real)) / model.omega1)
        q = np.abs(ds2.q_f.isel(mode=0).values)
        tenth = q.size // 10
        amp_ratio = float(q[-tenth:].max() / q[:tenth].max())
        claims += [
            _claim("2", "total energy of the closed loop remains constant (Fig. 2c)",
                   "max |E-hat(t) - E-hat(0)| / E-hat(0)", drift, drift < 1e-6),
            _claim("2", "the matched equilibrium is a centre (undamped)",
                   "max |Re(lambda)| / omega_1 of the linearised loop", centre, centre < 1e-9,
                   "by-construction"),
            _claim("2", "the phase plane of q_f is a closed orbit (Fig. 2d)",
                   "peak |q_f| in the last tenth / first tenth of the record", amp_ratio,
                   abs(amp_ratio - 1) < 0.05),
        ]
        files += save_figure(plot_response(ds2, title="Figure 2: CL control without damping injection "
                                           f"({g2})"), out / "figure2")
        write_netcdf_atomic(ds2, out / "figure2.nc")
        files.append(str(out / "figure2.nc"))
        bar.advance(task)

        # Figure 3: damping injected ------------------------------------------------------
        c3 = design_controlled_lagrangian(model, gains)
        ds3 = simulate(plant, c3, x0, s.t_fig3, rtol=s.rtol, atol=s.atol, n_save=s.n_save)
        e3 = ds3.energy.values
        decay = float(e3[-1] / e3[0])
        rise = float(np.max(np.diff(e3)) / e3[0])
        q3 = np.abs(ds3.q_f.isel(mode=0).values)
        qfin = float(q3[-(q3.size // 10):].max() / s.q_f0)
        th = np.abs(ds3.q_theta.values)
        th_ratio = float(th[-1] / th.max())
        ev3 = linearize(plant, c3).eigenvalues
        slow = ev3[np.argmax(ev3.real)]
        focus = bool(np.all(ev3.real < 0) and abs(slow.imag) > 0)
        claims += [
            _claim("3", "beam vibration decays toward zero (Fig. 3a)",
                   "peak |q_f| over the last tenth / q_f(0)", qfin, qfin < 1e-2),
            _claim("3", "the total energy of the closed loop decays toward zero (Fig. 3c)",
                   "E-hat(t_end) / E-hat(0) (decay factor)", decay, decay < 1e-3),
            _claim("3", "the energy never increases, dE-hat/dt = -omega (W-hat^T qdot)^2 <= 0 (eq. 16)",
                   "max_k (E-hat(t_k+1) - E-hat(t_k)) / E-hat(0)", rise, rise <= 1e-9),
            _claim("3", "the hub angle is regulated (Fig. 3b)",
                   "|q_theta(t_end)| / max |q_theta|", th_ratio, th_ratio < 1e-2),
            _claim("3", "the equilibrium becomes a stable focus after damping injection",
                   "slowest eigenvalue of the linearised loop [1/s]",
                   {"real": float(slow.real), "imag": float(slow.imag)}, focus),
        ]
        fig3 = plot_response(ds3, title=f"Figure 3: CL control with damping injection ({gains})",
                             log_energy=True)
        files += save_figure(fig3, out / "figure3")
        write_netcdf_atomic(ds3, out / "figure3.nc")
        files.append(str(out / "figure3.nc"))
        bar.advance(task)

        # Figure 4: beam-length error on the plant only -------------------------------------
        ds4, labels = [], []
        expected = {-0.06: "asymptotically stable", -0.07: "stable", -0.09: "unstable"}
        for dl in FIG4_LENGTH_ERRORS:
            p4 = plant.perturbed("length", dl)
            d = simulate(p4, c3, x0, s.t_fig4, rtol=s.rtol, atol=s.atol, n_save=s.n_save)
            rate = envelope_rate(d, max_amplitude=0.3 * model.device.thickness)
            lin = linearize(p4, c3).max_real
            want_growth = expected[dl] == "unstable"
            claims.append(_claim(
                "4", f"l~ = {dl:+.2f}: {expected[dl]}",
                "growth rate of the q_f envelope from the nonlinear run [1/s] "
                "(linearised max Re(lambda) beside it)",
                {"nonlinear": rate, "linearised": lin},
                (rate > 0 and lin > 0) if want_growth else (rate < 0 and lin < 0), "calibrated"))
            labels.append(f"$\\tilde l$ = {dl:+.2f} ({expected[dl]}; rate {rate:+.0f} 1/s)")
            write_netcdf_atomic(d, out / f"figure4_{abs(dl):.2f}.nc")
            files.append(str(out / f"figure4_{abs(dl):.2f}.nc"))
            ds4.append(d)
            bar.advance(task)
        files += save_figure(plot_figure4(ds4, labels, title="Figure 4: fixed gains, beam-length error on "
                                          "the plant"), out / "figure4")

        crit = critical_perturbations(model, c3, "length", delta_range=(-0.3, 0.3), n_grid=121)
        lower = crit.lower.delta if crit.lower else None
        claims.append(_claim(
            "4", "stable for l~ beyond -0.07, unstable below -0.08: the critical l~ lies in (-0.08, -0.07)",
            "critical relative length error (eigenvalues, Brent to 1e-6)",
            {"critical": lower, "crossing": crit.lower.crossing if crit.lower else None,
             "frequency_rad_s": crit.lower.frequency_rad_s if crit.lower else None},
            lower is not None and -0.08 < lower < -0.07, "calibrated"))
        bar.advance(task)
        variants = [(0.1, 0.05), (10.0, 0.05), (0.1, 2.0), (10.0, 2.0)]
        crits = [critical_lower_length(gains.replace(epsbar=eb, omegabar=ob), model) for eb, ob in variants]
        spread = float(np.nanmax(np.abs(np.array(crits) - lower))) if lower is not None else float("nan")
        claims.append(_claim(
            "4", "eps and omega do not contribute to robust stability (section 4)",
            "max |critical l~(epsbar, omegabar) - critical l~(default)| over epsbar in {0.1, 10}, "
            "omegabar in {0.05, 2}", spread, spread < 1e-4))
        bar.advance(task)
        agreement = crit.agreement()
        claims.append(_claim(
            "4", "eq. (34): positive definiteness of the mapped Hessian decides robust stability",
            "grid points in l~ in [-0.3, 0.3] where eq. (34) says stable but the eigenvalues say unstable",
            agreement, agreement["paper_fails"] == 0))
        bar.advance(task)

    summary = {
        "claims": claims,
        "all_hold": all(c["holds"] for c in claims),
        "all_independent_hold": all(c["holds"] for c in claims if c["basis"] == "independent"),
        "bases": BASES,
        "gains": gains.to_dict(),
        "gains_si": gains.to_si(model).to_dict(),
        "device": model.device.to_dict(),
        "theory": model.theory,
        "initial_condition": {"q_f_m": s.q_f0, "q_theta_rad": 0.0, "velocities": 0.0,
                              "note": "the paper's 'q_f = 1e-7 um' read as 1e-7 m (DESIGN.md)"},
        "settings": s.__dict__,
        "files": files,
        "elapsed_s": time.perf_counter() - start,
        "microbeam_version": __version__,
    }
    write_json_atomic(summary, out / "summary.json")
    return summary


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
                     f"{json.dumps(to_jsonable(c['value']))} -> {mark}{basis}")
    return lines
