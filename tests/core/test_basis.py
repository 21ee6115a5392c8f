"""The assumed-mode basis and the strain-gradient clamp conditions (issue 11, item 6).

The exact frequencies below solve the sixth-order equation ``c33 w'''''' - c22 w'''' = rho A w_tt``
of the strain-gradient cantilever with its complete boundary conditions
(docs/theory/strain_gradient.md derives them): a 6x6 boundary determinant of exponential
solutions, solved in 40-digit arithmetic, for the Table 1 device with l0 = l1 = l2 = l.

* ``N``: the natural strain-gradient clamp ``c33 w'''(0) = 0`` (w'' free) and the natural free end;
* ``K``: the clamp of Kong et al. (2009), ``w''(0) = 0``, and the natural free end.

The clamped-free basis converges to the beam "NR" that keeps the basis's w''(L) = 0 (within 6e-11
of N for this device), from above and only to ~1e-8 here because the boundary layer of width L/rho
is not resolved; the Kong basis (modes + a clamp boundary-layer function, constrained to
w''(0) = 0) converges to K (to its own limit "KR", within 6e-11 of K here).
"""

from __future__ import annotations

import numpy as np
import pytest

from microbeam.errors import ParameterError
from microbeam.model.assembly import HubBeamModel
from microbeam.model.basis import basis
from microbeam.model.params import TABLE1
from microbeam.model.spec import Clamp, ModelSpec
from microbeam.model.theories import with_length_scale

#: Exact omega_1..3 [rad/s] of the Table 1 device (h = 3 um) for h/l = 1, 2, 4.
EXACT = {
    1: {"N": (347182.029576, 2175820.09505, 6092664.33309),
        "K": (348222.144567, 2182305.56535, 6110742.35331)},
    2: {"N": (187731.892911, 1176526.88804, 3294450.45130),
        "K": (188251.942759, 1179770.79722, 3303495.73660)},
    4: {"N": (117984.062836, 739405.921224, 2070414.17161),
        "K": (118244.078234, 741029.354336, 2074944.73180)},
}


def device(h_over_l: int):
    return with_length_scale(TABLE1, "strain-gradient", TABLE1.thickness / h_over_l)


@pytest.mark.parametrize("h_over_l", sorted(EXACT))
def test_kong_clamp_converges_to_the_exact_kong_beam(h_over_l):
    exact = np.array(EXACT[h_over_l]["K"])
    errs = []
    for n in (4, 8, 16):
        spec = ModelSpec(n, "strain-gradient", clamp="kong")
        w = HubBeamModel.from_device(device(h_over_l), spec).frequencies_locked
        errs.append((w[:3] - exact) / exact)
    errs = np.array(errs)
    assert np.all(errs > -2e-11)  # upper bounds (to the exact values' 12 digits)
    assert np.all(np.diff(errs, axis=0) <= 1e-12)  # converging
    assert np.all(errs[-1] < [1e-10, 5e-10, 2e-9])


@pytest.mark.parametrize("h_over_l", sorted(EXACT))
def test_natural_clamp_bounds_the_natural_beam_from_above(h_over_l):
    exact = np.array(EXACT[h_over_l]["N"])
    for n in (3, 16):
        w = HubBeamModel.from_device(device(h_over_l), ModelSpec(n, "strain-gradient")).frequencies_locked[:3]
        err = (w - exact) / exact
        assert np.all(err >= 0) and np.all(err <= [2e-8, 2e-7, 5e-7])


def test_the_two_clamps_differ_by_the_boundary_layer_length():
    """Kong's clamp stiffens the fundamental by about 2 sqrt(c33/c22) / L (0.30 % here, h/l = 1)."""
    d = device(1)
    kong = HubBeamModel.from_device(d, ModelSpec(8, "strain-gradient", clamp="kong")).frequencies_locked[0]
    nat = HubBeamModel.from_device(d, ModelSpec(8, "strain-gradient")).frequencies_locked[0]
    assert kong / nat - 1 == pytest.approx(EXACT[1]["K"][0] / EXACT[1]["N"][0] - 1, rel=1e-5)
    assert 2.9e-3 < kong / nat - 1 < 3.1e-3


def test_kong_basis_satisfies_its_clamp_and_is_orthonormal():
    rho = 667.7
    b = basis(6, "kong", rho)
    np.testing.assert_allclose((b.shapes[0] * b.weights) @ b.shapes[0].T, np.eye(6), atol=1e-12)
    # w''(0) = 0 holds by construction (psi'' = phi'' - phi''(0) e^{-rho xi}); the frequencies
    # above test it. Near the clamp the curvature falls off over the layer instead of jumping to 0:
    x0 = b.nodes[0]
    assert x0 < 1e-3 / rho * 300
    raw = np.abs(b.shapes[2][:, 0])  # psi''(x0) = O(rho x0) phi''(0), small at the first node
    assert np.all(raw < 0.2 * np.abs(b.shapes[2]).max(axis=1))
    assert np.abs(b.shapes[0][:, 0]).max() < 1e-8 and np.abs(b.shapes[1][:, 0]).max() < 1e-4  # w, w' -> 0
    assert b.nodes.min() < 0.25 / rho  # the layer is resolved by graded panels


def test_kong_model_keeps_the_rest_of_the_physics():
    m = HubBeamModel.from_device(device(1), ModelSpec(3, "strain-gradient", clamp="kong", kinetics="full"))
    assert m.clamp == "kong" and m.summary()["clamp"] == "kong"
    np.testing.assert_allclose(m.mass_matrix[:-1, :-1], TABLE1.beam_mass * np.eye(3), rtol=1e-12,
                               atol=1e-14 * TABLE1.beam_mass)
    again = m.rebuild(n_modes=2)
    assert again.clamp == "kong" and again.kinetics == "full" and again.n_modes == 2


def test_clamp_errors():
    assert Clamp.names() == ("natural", "kong")
    with pytest.raises(ParameterError, match="Unknown clamp 'hinged'; valid clamps are natural, kong"):
        HubBeamModel.from_device(TABLE1, ModelSpec(1, clamp="hinged"))
    with pytest.raises(ParameterError, match=r"clamp='kong' needs one device with a higher-order rigidity"):
        HubBeamModel.from_device(TABLE1, ModelSpec(1, "paper", clamp="kong"))
    with pytest.raises(ParameterError, match=r"clamp='kong' needs a finite boundary-layer parameter"):
        basis(2, "kong")
