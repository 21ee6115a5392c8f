"""The model layer: device, modal basis, Rayleigh–Ritz assembly (eqs. 1–4), kinetics and plant.

* :mod:`~microbeam.model.params` - :class:`Device` (SI; Table 1 is :data:`TABLE1`);
* :mod:`~microbeam.model.modes`, :mod:`~microbeam.model.basis`, :mod:`~microbeam.model.integrals` -
  the assumed modes of eq. (3) and their integrals;
* :mod:`~microbeam.model.theories` - potential energy (eq. 1 and its size-dependent relatives);
* :mod:`~microbeam.model.kinetics` - kinetic energy (eq. 2, conventional, full kinematics);
* :mod:`~microbeam.model.assembly` - :class:`HubBeamModel`, the matrices of eq. (4);
* :mod:`~microbeam.model.plant` - :class:`Plant`, the simulated plant and its perturbations (eq. 28);
* :mod:`~microbeam.model.scenario` - TOML scenario files with units.
"""

from microbeam.model.assembly import HubBeamModel
from microbeam.model.params import TABLE1, Device
from microbeam.model.plant import Plant

__all__ = ["TABLE1", "Device", "HubBeamModel", "Plant"]
