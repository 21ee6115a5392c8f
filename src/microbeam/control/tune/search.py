"""Gain synthesis with a robustness certificate: :func:`tune` (docs/tuning.md).

Given a device, an uncertainty set of relative parameter changes (eq. 28) and an objective,
:func:`tune` searches the normalised gains of the controlled Lagrangian -- the paper's
``(abar1, abar2, abar3, epsbar, omegabar)`` (eqs. 10, 14, 20) on a one-mode design, or the N-mode
family of docs/nmode.md -- with scipy's differential evolution (seeded, vectorised: every
generation is one batch of P candidates times S points of the set through
:meth:`~microbeam.control.tune.objective.TuneProblem.evaluate`), polishes the best candidate with a
bounded Nelder-Mead search, and certifies the result on a denser evaluation of the set
(:func:`~microbeam.control.tune.set_certificate.certify`), then proves it stable on every point of
the set in ball arithmetic (:func:`~microbeam.control.tune.proof.prove_design`, within a budget of
sub-boxes). The paper's default gains are certified on the same set for comparison.
"""

from __future__ import annotations

import math
import time

import numpy as np
from scipy.optimize import differential_evolution, minimize

from microbeam.control.certificate import check_gains
from microbeam.control.gains import DEFAULT_GAINS
from microbeam.control.lagrangian import design_controlled_lagrangian
from microbeam.control.margins import stability_margins
from microbeam.control.tune.hardware import hardware_constraints, search_convergence
from microbeam.control.tune.objective import TuneObjective, TuneProblem
from microbeam.control.tune.proof import DEFAULT_PROOF_BOXES, check_proof_boxes, prove_design
from microbeam.control.tune.result import TuneResult
from microbeam.control.tune.sampled import sampled_certificate
from microbeam.control.tune.scores import decay_scores, nominal_peak_torque, size_scores
from microbeam.control.tune.set_certificate import certify
from microbeam.control.tune.space import GainSpace, default_space
from microbeam.control.tune.uncertainty import UncertaintySet, parse_uncertainty
from microbeam.errors import ParameterError
from microbeam.model.assembly import HubBeamModel
from microbeam.model.params import TABLE1, Device
from microbeam.model.plant import Plant
from microbeam.model.spec import ModelSpec
from microbeam.progress import progress_bar

__all__ = ["default_design", "default_search_grid", "tune"]


def default_design(model: HubBeamModel):
    """The paper's default design on ``model``, or ``None`` where its gains violate eq. (26) there.

    :data:`~microbeam.control.gains.DEFAULT_GAINS` were chosen for Table 1; on another device
    (a heavier hub, a metre-scale link) they may violate the conditions of eqs. (22)-(26), and the
    comparison with them is then reported as not possible rather than failing the search.

    Parameters
    ----------
    model : HubBeamModel
        One-mode design model (paper kinetics).

    Returns
    -------
    ControlledLagrangian or None
        The design, or None when eq. (26) fails.
    """
    if not check_gains(model, DEFAULT_GAINS).valid:
        return None
    return design_controlled_lagrangian(model, DEFAULT_GAINS)


def default_search_grid(dimension: int, n_plant_modes: int) -> int:
    """Points per axis of the set evaluated for every candidate (about 20 to 100 points in all).

    Parameters
    ----------
    dimension : int
        Number of uncertain parameters d.
    n_plant_modes : int
        Modes of the plant (an 8-mode linearisation costs about 40 one-mode ones).

    Returns
    -------
    int
        Points per axis (>= 2).
    """
    if dimension == 1:
        return 21 if n_plant_modes <= 2 else 9
    return max(2, int((100 if n_plant_modes <= 2 else 30) ** (1.0 / dimension)))


def _positive_int(name: str, value, minimum: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise ParameterError(f"{name} = {value!r} must be an integer >= {minimum}.")
    return int(value)


def _constraints(obj: TuneObjective, check, cert, peak: float, gain) -> dict:
    """Each constraint of ``obj`` on the final design, with the exact value (torque by simulate, damping
    over the certificate's points) and whether it holds."""
    out = {}

    def item(name, limit, value, upper):
        out[name] = {
            "limit": limit,
            "value": float(value),
            "holds": bool(value <= limit if upper else value >= limit),
        }

    if obj.min_condition_margin is not None:
        item(
            "min_condition_margin",
            obj.min_condition_margin,
            min(float(c.margin) for c in check.conditions),
            False,
        )
    if obj.max_peak_torque is not None:
        item("max_peak_torque", obj.max_peak_torque, peak, True)
    if obj.min_damping_ratio is not None:
        item("min_damping_ratio", obj.min_damping_ratio, cert.worst_case_damping_ratio, False)
    if obj.max_feedback_gain is not None:
        item("max_feedback_gain", obj.max_feedback_gain, float(np.max(gain)), True)
    if obj.kind == "size":
        item("min_decay", obj.min_decay, cert.worst_case_decay_rate + cert.tolerance, False)
    return out


def _start(space: GainSpace) -> np.ndarray:
    """The paper's default gains (or the N-mode hub PD of the same epsbar, omegabar) as a search vector."""
    g = DEFAULT_GAINS
    v = {
        "abar1": g.abar[0],
        "abar2": g.abar[1],
        "abar3": g.abar[2],
        "epsbar": g.epsbar,
        "omegabar": g.omegabar,
        "sigmabar": 1.0,
        "betabar": 1.0,
    }
    x = np.array([math.log10(v[n]) if lg else v[n] for n, lg in zip(space.names, space.log, strict=True)])
    b = np.array(space.search_bounds())
    return np.clip(x, b[:, 0], b[:, 1])


def tune(
    uncertainty: UncertaintySet | str,
    *,
    device: Device = TABLE1,
    objective: TuneObjective | str = "decay",
    n_modes: int = 1,
    design_modes: int = 1,
    theory: str = "paper",
    plant: ModelSpec | None = None,
    space: GainSpace | None = None,
    seed: int = 0,
    restarts: int = 3,
    maxiter: int | None = None,
    popsize: int = 15,
    search_grid: int | None = None,
    n_shells: int = 10,
    polish: bool = True,
    certificate_grid: int | None = None,
    confirm: bool = True,
    compare_defaults: bool = True,
    proof: bool = True,
    proof_boxes: int = DEFAULT_PROOF_BOXES,
    progress: bool = False,
) -> TuneResult:
    """Tune the controlled-Lagrangian gains for robustness over an uncertainty set, with a certificate.

    Parameters
    ----------
    uncertainty : UncertaintySet or str
        Relative changes (eq. 28), e.g. ``"length=-0.1:0.1,youngs_modulus=-0.05:0.05"``.
    device : Device
        Nominal device (default Table 1).
    objective : TuneObjective or str
        ``"decay"`` (maximise the worst-case decay rate) or ``"size"`` (maximise the set scale
        for ``min_decay``), with optional constraints (:class:`TuneObjective`).
    n_modes : int
        Modes N of the plant.
    design_modes : int
        Modes K of the design model: 1 is the paper's design (eqs. 5-20), K > 1 the N-mode
        controlled Lagrangian (docs/nmode.md).
    theory : str
        Potential-energy formulation of design model and plant.
    plant : ModelSpec, optional
        The plant's model, any kinetics and nonlinearity (default ``ModelSpec(n_modes, theory)``:
        eqs. 1-2); its N and theory replace ``n_modes`` and ``theory``. The design model keeps
        eq. (2) (a constant mass matrix, as eqs. 5-20 need); the search, the certificate and the
        nonlinear confirmation all run on this plant.
    space : GainSpace, optional
        Box of searched gains (default :func:`default_space` of the family).
    seed : int
        Seed of the search: the same seed gives the same result.
    restarts : int
        Independent runs of differential evolution (seeds spawned from ``seed``); the best is kept
        (the landscape has several basins).
    maxiter : int, optional
        Generations of differential evolution (default 300; 150 for plants with N > 2).
    popsize : int
        Population size multiplier of differential evolution (P = popsize x searched gains).
    search_grid : int, optional
        Points per axis of the set during the search (default :func:`default_search_grid`).
    n_shells : int
        Nested sets evaluated by the size objective.
    polish : bool
        Refine the best candidate with a bounded Nelder-Mead search.
    certificate_grid : int, optional
        Points per axis of the certificate's grid (default ``min(401, 4000^(1/d))``).
    confirm : bool
        Confirm the worst point by a nonlinear simulation.
    compare_defaults : bool
        Certify the paper's default gains on the same set.
    proof : bool
        Prove the final design over the certified set in ball arithmetic
        (:func:`~microbeam.control.tune.proof.prove_design`: the continuous loop, and the sampled
        loop with its delay when ``objective`` has ``max_sample_rate``).
    proof_boxes : int
        Budget of sub-boxes of each proved loop: a proof that does not end within it is undecided.
    progress : bool
        Show a progress bar on stderr.

    Returns
    -------
    TuneResult
        Gains, certificate, proof, search summary and timings.
    """
    t0 = time.perf_counter()
    if plant is not None:
        if not isinstance(plant, ModelSpec):
            raise ParameterError(f"plant must be a microbeam ModelSpec, got {type(plant).__name__}.")
        n_modes, theory = plant.n_modes, plant.theory
    unc = uncertainty if isinstance(uncertainty, UncertaintySet) else parse_uncertainty(uncertainty)
    obj = objective if isinstance(objective, TuneObjective) else TuneObjective(kind=objective)
    n_modes, design_modes = _positive_int("n_modes", n_modes), _positive_int("design_modes", design_modes)
    seed, popsize = _positive_int("seed", seed, 0), _positive_int("popsize", popsize, 2)
    n_shells, restarts = _positive_int("n_shells", n_shells), _positive_int("restarts", restarts)
    maxiter = _positive_int("maxiter", maxiter if maxiter is not None else (300 if n_modes <= 2 else 150))
    proof_boxes = check_proof_boxes(proof_boxes)
    if not isinstance(device, Device):
        raise ParameterError(f"device must be a microbeam Device, got {type(device).__name__}.")
    space = space or default_space("paper" if design_modes == 1 else "nmode")
    model = HubBeamModel.from_device(device, ModelSpec(design_modes, theory))
    plant_model = (Plant.from_model(model, n_modes) if plant is None or plant == ModelSpec(n_modes, theory)
                   else Plant.from_device(device, plant))
    problem = TuneProblem(model, plant_model, unc, space, obj)
    n_axis = (
        _positive_int("search_grid", search_grid, 2)
        if search_grid is not None
        else (default_search_grid(unc.dimension, n_modes))
    )
    if obj.kind == "decay":
        points, shell = unc.grid(n_axis), None
    else:
        points, shell = unc.shells(n_shells, max(2, min(n_axis, 5)))
    plants = problem.plants_at(points)
    count = {"candidates": 0, "linearised": 0}

    def scores(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        batch = problem.evaluate(x, points, plants)
        count["candidates"] += len(x)
        count["linearised"] += batch.n_linearised
        if shell is None:
            f, worst, _ = decay_scores(problem, batch)
            return f, worst, np.full(len(x), np.nan)
        f, scale = size_scores(problem, batch, shell)
        return f, np.min(batch.decay, axis=1), scale

    with progress_bar(progress, restarts * maxiter + 4, "tune: searching gains") as advance:
        runs = []
        for child in np.random.SeedSequence(seed).spawn(restarts):
            r = differential_evolution(
                lambda X: scores(X.T)[0],
                space.search_bounds(),
                maxiter=maxiter,
                popsize=popsize,
                tol=1e-7,
                rng=np.random.default_rng(child),
                polish=False,
                vectorized=True,
                updating="deferred",
                x0=_start(space),
                callback=lambda intermediate_result: advance(1),
            )
            advance(maxiter - r.nit)
            runs.append(r)
        res = min(runs, key=lambda r: float(r.fun))
        best, best_f = np.asarray(res.x, dtype=float), float(res.fun)
        if polish:
            loc = minimize(
                lambda x: float(scores(x[None])[0][0]),
                best,
                method="Nelder-Mead",
                bounds=space.search_bounds(),
                options={"maxfev": 40 * len(best), "xatol": 1e-7, "fatol": 1e-12},
            )
            if float(loc.fun) < best_f:
                best, best_f = np.asarray(loc.x, dtype=float), float(loc.fun)
        advance(1)
        f_best, worst_search, scale_best = (float(v[0]) for v in scores(best[None]))
        gains = space.to_gains(best)
        ctrl = space.design(model, gains)
        scale = None if shell is None else float(scale_best)
        cset = unc if shell is None else unc.scaled(max(scale, 1e-6))
        cert = certify(ctrl, problem.plant, cset, n_grid=certificate_grid, confirm=False)
        if shell is not None:  # shrink the set until the certificate keeps the required rate
            for _ in range(30):
                if cert.worst_case_decay_rate >= obj.min_decay - cert.tolerance or scale <= 1e-6:
                    break
                scale *= 0.98
                cset = unc.scaled(max(scale, 1e-6))
                cert = certify(ctrl, problem.plant, cset, n_grid=certificate_grid, confirm=False)
        if confirm:
            cert = certify(ctrl, problem.plant, cset, n_grid=certificate_grid, confirm=True)
        advance(1)
        defaults = None
        if compare_defaults:
            m1 = model if design_modes == 1 else HubBeamModel.from_device(device, ModelSpec(1, theory))
            dctrl = default_design(m1)
        if compare_defaults and dctrl is None:
            violated = [f"{c.equation} {c.expression}" for c in check_gains(m1, DEFAULT_GAINS).violated]
            defaults = {"gains": DEFAULT_GAINS.to_dict(), "valid": False, "violated": violated}
        elif compare_defaults:
            dcert = certify(dctrl, problem.plant, cset, n_grid=certificate_grid, confirm=False)
            defaults = {
                "valid": True,
                "gains": DEFAULT_GAINS.to_dict(),
                "nominal_decay_rate_1_s": dcert.nominal_decay_rate,
                "worst_case_decay_rate_1_s": dcert.worst_case_decay_rate,
                "worst_case_point": dcert.worst_case_point,
                "stable_on_set": dcert.stable,
                "nominal_peak_torque_N_m": nominal_peak_torque(
                    problem.plant, dctrl, obj.initial_deflection, obj.torque_periods
                ),
            }
        advance(1)
        peak = nominal_peak_torque(problem.plant, ctrl, obj.initial_deflection, obj.torque_periods)
        advance(1)
        proved = prove_design(problem.plant, ctrl, cset, obj, max_boxes=proof_boxes) if proof else None
        sampled, hw = None, None
        if obj.sample_rate_hz is not None:
            from microbeam.implement.implementation import Implementation

            hw = Implementation(rate_hz=obj.sample_rate_hz, delay_samples=obj.delay_samples)
            sampled = sampled_certificate(problem.plant, ctrl, cset, hw, n_grid=certificate_grid)
        margins = stability_margins(problem.plant, ctrl, hw if obj.sample_rate_hz is not None else None)
        advance(1)
    check = space.check(model, gains)
    searched_peak, gain = problem.nominal_response(ctrl)  # the peak the search bounded (sampled if tuned so)
    checked = float(np.ravel(searched_peak)[0]) if obj.sample_rate_hz is not None else peak
    constraints = _constraints(obj, check, cert, checked, gain)
    constraints.update(hardware_constraints(obj, problem.plant, ctrl))
    search = {
        "objective_value": f_best,
        "worst_decay_rate_on_search_points_1_s": worst_search,
        "set_scale_on_search_points": None if shell is None else float(scale_best),
        "generations": int(sum(r.nit for r in runs)),
        "restart_values": [float(r.fun) for r in runs],
        "message": str(res.message),
        **search_convergence([float(r.fun) for r in runs], [not r.success for r in runs]),
        "points_per_axis": n_axis,
        "search_points": len(points),
        "bounds_active": space.at_bounds(best),
        "x": best.tolist(),
    }
    return TuneResult(
        gains=gains,
        controller=ctrl,
        check=check,
        certificate=cert,
        uncertainty=unc,
        certified_set=cset,
        set_scale=scale,
        objective=obj,
        space=space,
        plant=problem.plant,
        search=search,
        nominal_peak_torque=peak,
        feasible=bool(check.valid) and all(c["holds"] for c in constraints.values()),
        constraints=constraints,
        defaults=defaults,
        evaluations=count["candidates"],
        linearisations=count["linearised"] + cert.evaluations,
        seconds=time.perf_counter() - t0,
        seed=seed,
        proof=proved,
        sampled=sampled,
        margins=margins.to_dict(),
    )
