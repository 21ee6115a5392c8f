"""What a sweep stores: the output variables of every sample and the result of one chunk."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from microbeam.integrate.status import Status
from microbeam.sweep.spec.reader import SweepSpec

__all__ = ["ChunkResult", "output_variables", "state_labels"]


def state_labels(n_modes: int) -> list[str]:
    """Names of the plant state components.

    Parameters
    ----------
    n_modes : int
        Modes N of the plant.

    Returns
    -------
    list of str
        ``["q_1", ..., "q_N", "q_theta", "qdot_1", ..., "qdot_N", "qdot_theta"]``.
    """
    q = [f"q_{r}" for r in range(1, n_modes + 1)] + ["q_theta"]
    return q + [f"qdot_{x[2:]}" for x in q]


def output_variables(spec: SweepSpec) -> dict[str, dict[str, Any]]:
    """Description of every output variable of a sweep (name -> dtype, extra dims, fill, attrs).

    Parameters
    ----------
    spec : SweepSpec
        The sweep (plant modes, coarse points).

    Returns
    -------
    dict
        ``{name: {"dtype", "dims", "shape", "fill", "units", "long_name"}}``; ``dims``
        and ``shape`` exclude the leading ``sample`` dimension.
    """
    m = 2 * (spec.n_modes + 1)

    def var(dtype, units, long_name, fill=None, dims=(), shape=()):
        if fill is None:
            fill = np.nan if np.dtype(dtype).kind == "f" else -1
        return {
            "dtype": dtype,
            "units": units,
            "long_name": long_name,
            "fill": fill,
            "dims": dims,
            "shape": shape,
        }

    out = {
        "evaluated_index": var("int64", "1", "index of the sample these results were computed for"),
        "status": var(  # int64: CF wants flag_values of the variable's type, and JSON attributes
            "int64",    # (Zarr) come back as int64 when a store is converted to NetCDF
            "1",
            Status.describe_codes(),
            fill=int(Status.NOT_COMPUTED),
        ),
        "valid_gains": var("bool", "1", "gains satisfy eqs. (22)-(26) on the design model", fill=False),
        "stable": var("bool", "1", "integrated to t_end and the shaped energy decreased", fill=False),
        "diverged": var("bool", "1", "the state left the bound or became non-finite", fill=False),
        "omega1": var("float64", "rad/s", "first locked-hub frequency of the plant"),
        "t_end": var("float64", "s", "horizon of this sample"),
        "t_final": var("float64", "s", "time reached"),
        "q_f_final": var("float64", "m", "|q_1| at t_final"),
        "q_f_peak": var("float64", "m", "max |q_1| over the accepted steps"),
        "tip_final": var("float64", "m", "|tip deflection| at t_final"),
        "tip_peak": var("float64", "m", "max |tip deflection| over the accepted steps"),
        "tau_peak": var("float64", "N m", "max |tau| over the accepted steps"),
        "settling_time": var("float64", "s", "last time |q_theta - theta_d| exceeded the settling band"),
        "energy_initial": var("float64", "J", "shaped energy E-hat (eq. 17) at t = 0"),
        "energy_final": var("float64", "J", "shaped energy E-hat (eq. 17) at t_final"),
        "energy_ratio": var("float64", "1", "energy_final / energy_initial"),
        "n_accepted": var("int64", "1", "accepted steps"),
        "n_rejected": var("int64", "1", "rejected steps"),
        "n_fev": var("int64", "1", "right-hand-side evaluations"),
        "x_final": var(
            "float64", "SI (m, rad, m/s, rad/s)", "plant state at t_final", dims=("state",), shape=(m,)
        ),
    }
    if spec.coarse_points:
        out["x_coarse"] = var(
            "float64",
            "SI (m, rad, m/s, rad/s)",
            "plant state at t = coarse_fraction * t_end (NaN after a stop)",
            dims=("coarse", "state"),
            shape=(spec.coarse_points, m),
        )
    return out


@dataclass(frozen=True)
class ChunkResult:
    """Outputs of one chunk of a sweep.

    Attributes
    ----------
    chunk : int
        Chunk index.
    start, stop : int
        Sample range ``[start, stop)``.
    outputs : dict of str to numpy.ndarray
        One array per :func:`output_variables` entry, leading axis ``stop - start``.
    seconds : float
        Wall time of the evaluation [s].
    pid : int
        Process that evaluated it.
    threads : int
        Numba threads it used.
    """

    chunk: int
    start: int
    stop: int
    outputs: dict[str, np.ndarray]
    seconds: float
    pid: int = 0
    threads: int = 0
