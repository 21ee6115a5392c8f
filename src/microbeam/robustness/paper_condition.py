"""The paper's robust-stability condition, eq. (34), evaluated beside the eigenvalues (eqs. 29–34).

The paper maps the uncertainty onto the controlled Lagrangian: with ``M_p = M + M~`` and
``g_p = g + g~`` the matched closed loop becomes

    (M-hat + M-hat M^-1 M~) q'' + (g-hat + M-hat M^-1 g~) = W-hat u_diss,

and eq. (34) asks that the Hessian ``blockdiag(d(g-hat + M-hat M^-1 g~)/dq,
M-hat + M-hat M^-1 M~)`` be positive definite. Neither block is symmetric in
general (the perturbed loop is not Lagrangian: circulatory forces appear), so
"positive definite" is read here as ``x^T A x > 0`` for all x, i.e. the
symmetric part is positive definite; :func:`paper_condition` reports that
verdict and how asymmetric the blocks are. It is neither necessary nor
sufficient for stability of a non-symmetric system, which is why the
eigenvalue result (:mod:`microbeam.robustness.critical`) is computed beside it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from microbeam.closed_loop import check_design_pair
from microbeam.control.certificate import shaped_hessian
from microbeam.control.lagrangian import ControlledLagrangian
from microbeam.docstrings import filldoc
from microbeam.model.assembly import HubBeamModel
from microbeam.model.plant import Plant
from microbeam.scaling import Scales

__all__ = ["PaperCondition", "paper_condition"]


@dataclass(frozen=True, eq=False)
class PaperCondition:
    """Eq. (34) evaluated for one perturbation.

    Attributes
    ----------
    holds : bool
        Both blocks have positive-definite symmetric parts.
    stiffness_block, mass_block : numpy.ndarray
        ``d(g-hat + M-hat M^-1 g~)/dq`` and ``M-hat + M-hat M^-1 M~`` at the equilibrium (SI).
    min_eig_stiffness, min_eig_mass : float
        Smallest eigenvalue of the symmetric part of each block, in the nondimensional
        units of the design model (sign decides).
    asymmetry : float
        Largest relative antisymmetric part of the two blocks (0 iff the perturbed loop is Lagrangian).
    """

    holds: bool
    stiffness_block: np.ndarray
    mass_block: np.ndarray
    min_eig_stiffness: float
    min_eig_mass: float
    asymmetry: float


@filldoc
def paper_condition(
    model: HubBeamModel, controller: ControlledLagrangian, name: str, delta: float
) -> PaperCondition:
    """The paper's robust-stability condition, eq. (34), for one perturbation (one-mode plant).

    Parameters
    ----------
    model : HubBeamModel
        Nominal design model (N = 1).
    controller : ControlledLagrangian
        Controller designed on ``model``.
    {param_name}
    delta : float
        Relative change.

    Returns
    -------
    PaperCondition
        The blocks of eq. (34) and the verdict.
    """
    check_design_pair(model, controller)
    plant = Plant.from_model(model, 1).with_changes({name: delta}).model
    m0 = model.mass_matrix
    mt = plant.mass_matrix - m0
    kt = np.zeros((2, 2))
    kt[0, 0] = plant.K1 - model.K1  # g~ linearised at the equilibrium
    mh = controller.m_hat
    proj = mh @ np.linalg.inv(m0)
    hu = shaped_hessian(model, controller.gains)[:2, :2]
    kb = hu + proj @ kt
    mb = mh + proj @ mt
    s = Scales.from_model(model)
    t = np.diag(s.coordinates) / math.sqrt(s.energy)
    tv = t / s.time

    def sym_min(a, w):
        b = w @ a @ w
        return float(np.linalg.eigvalsh(0.5 * (b + b.T)).min()), b

    ek, kbn = sym_min(kb, t)
    em, mbn = sym_min(mb, tv)
    asym = max(np.abs(x - x.T).max() / np.abs(x).max() for x in (kbn, mbn))
    return PaperCondition(holds=bool(ek > 0 and em > 0), stiffness_block=kb, mass_block=mb,
                          min_eig_stiffness=ek, min_eig_mass=em, asymmetry=float(asym))
