"""Doors to other tools: python-control state-space objects and MATLAB ``.mat`` files.

* :mod:`~microbeam.export.doors` - plant and closed-loop state-space systems, MATLAB export.
"""

from microbeam.export.doors import (
    SIGNAL_UNITS,
    closed_loop_statespace,
    model_mat_contents,
    plant_input_matrix,
    plant_statespace,
    signal_unit,
    statespace,
    write_model_mat,
)

__all__ = [
    "SIGNAL_UNITS",
    "closed_loop_statespace",
    "model_mat_contents",
    "plant_input_matrix",
    "plant_statespace",
    "signal_unit",
    "statespace",
    "write_model_mat",
]
