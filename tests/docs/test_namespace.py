"""The top-level namespace: the main entry points, loaded lazily."""

from __future__ import annotations

import importlib
import subprocess
import sys

import pytest


def test_import_microbeam_loads_nothing_else():
    code = ("import sys, microbeam\n"
            "heavy = ('microbeam.', 'numpy', 'scipy', 'numba')\n"
            "print(sorted(m for m in sys.modules if m.startswith(heavy)))\n"
            "from microbeam import HubBeamModel\n"
            "print('microbeam.model.assembly' in sys.modules)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=False)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.splitlines() == ["[]", "True"]


def test_every_entry_point_is_the_object_of_its_module():
    import microbeam

    names = [n for n in microbeam.__all__ if n != "__version__"]
    assert {"HubBeamModel", "Plant", "design_controlled_lagrangian", "linearize", "statespace",
            "critical_perturbations", "digital_loop", "reproduce"} <= set(names)
    for name in names:
        home = importlib.import_module(microbeam._ENTRY_POINTS[name])
        assert getattr(microbeam, name) is getattr(home, name), name
        assert not isinstance(getattr(microbeam, name), type(microbeam)), name  # never a submodule
    assert set(names) <= set(dir(microbeam))
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        microbeam.nope  # noqa: B018
