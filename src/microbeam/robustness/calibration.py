"""How the default gains were chosen: the critical length error as a function of the gains (Figure 4).

The paper gives no gains. :func:`calibrate_default_gains` finds abar2 so that the
critical beam-length error of the fixed-gain loop lies in the middle of the interval
the paper reports (-0.08, -0.07); :data:`microbeam.control.gains.DEFAULT_GAINS` keeps
the result (docs/gains.md has the table).
"""

from __future__ import annotations

from microbeam.control.gains import Gains
from microbeam.control.lagrangian import design_controlled_lagrangian
from microbeam.docstrings import filldoc
from microbeam.model.assembly import HubBeamModel
from microbeam.model.plant import Plant
from microbeam.robustness.critical import critical_perturbations
from microbeam.roots import brentq

__all__ = ["calibrate_default_gains", "critical_lower_length"]


@filldoc
def critical_lower_length(gains: Gains, model: HubBeamModel | None = None, *, xtol: float = 1e-7,
                          plant: Plant | None = None) -> float:
    """Critical relative beam-length error below 0 for the CL controller with ``gains`` (Figure 4).

    Parameters
    ----------
    {gains}
    model : HubBeamModel, optional
        Design model; default Table 1 with one mode.
    xtol : float
        Tolerance.
    plant : Plant, optional
        The nominal plant whose length is changed (default: the design model).

    Returns
    -------
    float
        The critical delta (nan if the loop stays stable down to delta = -0.5).
    """
    model = model or HubBeamModel.from_device()
    ctrl = design_controlled_lagrangian(model, gains)
    res = critical_perturbations(model, ctrl, "length", delta_range=(-0.5, 0.01), n_grid=52, xtol=xtol,
                                 plant=plant)
    return res.lower.delta if res.lower else float("nan")


def calibrate_default_gains(
    target: float = -0.075,
    *,
    abar1: float = 1.0,
    abar3: float = 1.0,
    epsbar: float = 1.0,
    omegabar: float = 0.2,
    bracket: tuple[float, float] = (1.8, 2.0),
    xtol: float = 1e-6,
) -> Gains:
    """Find abar2 so that the critical beam-length error of the CL loop equals ``target``.

    This is how :data:`microbeam.control.gains.DEFAULT_GAINS` was chosen: the
    paper does not give its gains but reports (Figure 4) that the fixed-gain
    loop is stable for l~ = -0.07 and unstable below -0.08. With abar1 = abar3 = 1
    the critical length error moves monotonically with abar2 (-0.30 at 1.5,
    -0.083 at 1.9), so Brent's method on abar2 puts it at ``target``, the middle
    of the paper's interval. The critical value does not depend on epsbar and
    omegabar (see :mod:`microbeam.robustness.undamped`), so those are chosen for the
    transient of Figure 3.

    Parameters
    ----------
    target : float
        Wanted critical relative length change (default -0.075).
    abar1, abar3, epsbar, omegabar : float
        The gains held fixed.
    bracket : tuple of float
        Interval of abar2 that brackets the target.
    xtol : float
        Tolerance on abar2.

    Returns
    -------
    Gains
        The calibrated gains.
    """
    model = HubBeamModel.from_device()

    def f(a2: float) -> float:
        return critical_lower_length(Gains((abar1, a2, abar3), epsbar, omegabar), model) - target

    a2 = brentq(f, *bracket, xtol=xtol)
    return Gains((abar1, float(a2), abar3), epsbar, omegabar)
