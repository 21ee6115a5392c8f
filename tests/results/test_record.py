"""One serialisation and one display of results from field metadata (:mod:`microbeam.record`)."""

from __future__ import annotations

import importlib
import json
import pkgutil
from dataclasses import dataclass

import numpy as np
import xarray as xr

from microbeam.implement import Implementation
from microbeam.integrate import Status
from microbeam.record import Record, field_info, quantity, short_repr, to_record


@dataclass(frozen=True, repr=False)
class _Run(Record):
    """A toy result."""

    status: Status = quantity("", "outcome")
    horizon: float = quantity("s", "requested horizon", key="t_end_s")
    peaks: tuple[float, ...] = quantity("m", "peak per mode")
    samples: np.ndarray = quantity("m", "raw samples", serialise=False)
    dataset: xr.Dataset | None = quantity(serialise=False, repr=False, default=None)


def _run() -> _Run:
    return _Run(Status.NONFINITE, 1e-3, (1.0, np.float64(2.0)), np.zeros((400, 3)),
                xr.Dataset({"x": ("time", np.zeros(5))}))


def test_to_dict_is_read_from_the_fields():
    d = _run().to_dict()
    assert d == {"status": "diverged", "t_end_s": 1e-3, "peaks": [1.0, 2.0]}
    assert json.loads(json.dumps(d)) == d and to_record(_run()) == d


def test_units_and_meanings_come_from_the_metadata():
    info = field_info(_Run)
    assert info["t_end_s"] == ("s", "requested horizon") and info["peaks"] == ("m", "peak per mode")
    assert "horizon" not in info and _run().field_info() == info


def test_repr_is_one_short_line():
    text = repr(_run())
    assert text == short_repr(_run())
    assert text == ("_Run(status=Status.NONFINITE, horizon=0.001, peaks=(1.0, np.float64(2.0)), "
                    "samples=array(shape=(400, 3), dtype=float64))")


def test_the_table_shows_the_declared_unit_and_meaning():
    html = _run()._repr_html_()
    assert "<code>t_end_s</code>" in html and "requested horizon" in html
    assert "<code>samples</code>" not in html


def test_implementation_repr_is_short_and_its_json_keeps_its_keys():
    impl = Implementation(2e6, delay_samples=1, tau_max=1e-9)
    assert len(repr(impl)) < 250 and repr(impl).startswith("Implementation(rate_hz=2e+06, delay_samples=1")
    assert impl.to_dict()["sample_rate_hz"] == 2e6 and impl.to_dict()["tau_max_N_m"] == 1e-9
    assert impl.field_info()["tau_max_N_m"][0] == "N m"
    assert impl == Implementation(2e6, delay_samples=1, tau_max=1e-9)  # still a value object


def _subclasses(cls: type) -> set[type]:
    out = set()
    for sub in cls.__subclasses__():
        out |= {sub} | _subclasses(sub)
    return out


def test_every_record_of_the_package_keeps_the_short_repr():
    """A record declared without ``repr=False`` would get the dataclass's long repr back."""
    for name in ("microbeam.implement", "microbeam.robustness", "microbeam.control.tune"):
        for mod in pkgutil.walk_packages(importlib.import_module(name).__path__, f"{name}."):
            importlib.import_module(mod.name)
    records = {c for c in _subclasses(Record) if c.__module__.startswith("microbeam.")}
    assert {"Implementation", "ImplementationReport", "DigitalLoop", "MinRateResult", "HybridResult",
            "WorstCaseResponse", "NonlinearConfirmation"} <= {c.__name__ for c in records}
    assert [c.__name__ for c in records if c.__repr__ is not Record.__repr__] == []
