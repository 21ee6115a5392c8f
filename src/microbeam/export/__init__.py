"""Doors to other tools: python-control state-space objects and MATLAB ``.mat`` files.

* :mod:`~microbeam.export.doors` - plant, closed-loop and sampled-loop state-space systems, MATLAB
  export with units;
* :mod:`~microbeam.export.loops` - the controller as a system for ``control.feedback``, the loop
  transfer at the plant input, nondimensional (well-scaled) variants.
"""

from microbeam.export.doors import (
    MAT_UNITS,
    SIGNAL_UNITS,
    closed_loop_statespace,
    digital_statespace,
    feedback_gain,
    mass_matrix_units,
    model_mat_contents,
    plant_input_matrix,
    plant_statespace,
    signal_unit,
    statespace,
    write_model_mat,
)
from microbeam.export.loops import (
    controller_statespace,
    loop_transfer,
    nondimensional_statespace,
    signal_scale,
)

__all__ = [
    "MAT_UNITS",
    "SIGNAL_UNITS",
    "closed_loop_statespace",
    "controller_statespace",
    "digital_statespace",
    "feedback_gain",
    "loop_transfer",
    "mass_matrix_units",
    "model_mat_contents",
    "nondimensional_statespace",
    "plant_input_matrix",
    "plant_statespace",
    "signal_scale",
    "signal_unit",
    "statespace",
    "write_model_mat",
]
