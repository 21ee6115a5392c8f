"""The ball-arithmetic closed loop of :mod:`microbeam.certify` on a damped device (structural damping)."""

from __future__ import annotations

import numpy as np
import pytest

from microbeam.certify import certify
from microbeam.certify.dual import Dual
from microbeam.certify.loop import BoxLoop
from microbeam.closed_loop import linearize
from microbeam.control.gains import DEFAULT_GAINS
from microbeam.control.lagrangian import design_controlled_lagrangian
from microbeam.model.assembly import HubBeamModel
from microbeam.model.params import TABLE1
from microbeam.model.plant import Plant

DAMPED = TABLE1.replace(damping_ratio=1e-2)


def _mid(a) -> np.ndarray:
    return np.array([[float(x.mid()) if hasattr(x, "mid") else float(x) for x in row] for row in a])


@pytest.fixture(scope="module")
def ctrl():
    return design_controlled_lagrangian(HubBeamModel.from_device(), DEFAULT_GAINS)


@pytest.mark.parametrize(("n_modes", "names"), [(1, ("length", "damping_ratio")), (3, ("length",))])
def test_ball_matrix_of_a_damped_plant_contains_the_float_one(ctrl, n_modes, names):
    plant = Plant.from_device(DAMPED, n_modes)
    loop = BoxLoop.build(plant, ctrl, names)
    centre = (0.1, -0.3)[: len(names)]
    point = loop.closed(centre, (0.0,) * len(names))
    lin = linearize(plant.with_changes(dict(zip(names, centre, strict=True))), ctrl)
    ev_ball = np.sort_complex(np.linalg.eigvals(_mid(point)))
    ev = np.sort_complex(lin.eigenvalues * loop.time_unit)
    np.testing.assert_allclose(ev_ball, ev, rtol=1e-7, atol=1e-9)
    undamped = BoxLoop.build(Plant.from_device(TABLE1.replace(length=TABLE1.length * 1.1), n_modes), ctrl,
                             names[:1]).closed((0.0,), (0.0,))
    assert np.max(np.abs(_mid(point) - _mid(undamped))) > 1e-3  # the damping is in the enclosure
    box = loop.closed(centre, (0.01,) * len(names), derivatives=True)
    for d in (tuple(c - 0.01 for c in centre), tuple(c + 0.01 for c in centre), centre):
        pt = loop.closed(d, (0.0,) * len(names))
        assert all(b.value.contains(p) for b, p in zip(box.ravel(), pt.ravel(), strict=True)
                   if isinstance(b, Dual))


def test_damping_widens_the_certified_length_range(ctrl):
    """Undamped, the default gains are unstable below l~ = -0.075; with zeta = 0.05 -0.1:0 is proved."""
    undamped = certify(HubBeamModel.from_device(), ctrl, "length=-0.1:0.0")
    damped = certify(HubBeamModel.from_device(DAMPED.replace(damping_ratio=0.05)), ctrl, "length=-0.1:0.0")
    assert undamped.verdict == "counterexample"
    assert damped.verdict == "proved", damped.verdict
