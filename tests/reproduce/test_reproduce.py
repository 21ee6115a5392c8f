"""Tests of the one-command reproduction of section 5 (reproduce.py): files, summary.json, claims."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from microbeam.closed_loop import linearize
from microbeam.control import DEFAULT_GAINS
from microbeam.io import CF_CONVENTIONS
from microbeam.paper.reproduce import FIG4_LENGTH_ERRORS, envelope_rate, main_summary_lines

PNG = b"\x89PNG\r\n\x1a\n"
PDF = b"%PDF-"
NETCDF = (b"\x89HDF\r\n\x1a\n", b"CDF\x01", b"CDF\x02")


def claims_of(summary: dict, figure: str) -> list[dict]:
    return [c for c in summary["claims"] if c["figure"] == figure]


def find(summary: dict, figure: str, text: str) -> dict:
    hits = [c for c in claims_of(summary, figure) if text in c["claim"]]
    assert len(hits) == 1, (figure, text, [c["claim"] for c in summary["claims"]])
    return hits[0]


# ----------------------------------------------------------------------------------------
# Files
# ----------------------------------------------------------------------------------------


def test_figures_and_datasets_exist_with_right_magic(reproduction):
    out, summary = reproduction
    for stem in ("figure2", "figure3", "figure4"):
        assert (out / f"{stem}.png").read_bytes()[:8] == PNG
        assert (out / f"{stem}.pdf").read_bytes()[:5] == PDF
    for name in ["figure2.nc", "figure3.nc", *[f"figure4_{d:+.2f}.nc" for d in FIG4_LENGTH_ERRORS]]:
        assert (out / name).read_bytes()[:8].startswith(NETCDF), name
    for f in summary["files"]:
        assert Path(f).is_file(), f
        assert Path(f).stat().st_size > 1000
    assert len(summary["files"]) == 6 + 2 + len(FIG4_LENGTH_ERRORS) + 1  # + report.html
    # nothing half-written left behind (atomic writes)
    assert not [p for p in out.iterdir() if p.name.endswith(".tmp")]


def test_summary_json_structure(reproduction):
    out, summary = reproduction
    on_disk = json.loads((out / "summary.json").read_text())
    assert on_disk == json.loads(json.dumps(summary))
    assert isinstance(on_disk["claims"], list) and len(on_disk["claims"]) >= 10
    for c in on_disk["claims"]:
        assert set(c) == {"figure", "claim", "quantity", "value", "holds", "basis"}
        assert c["basis"] in summary["bases"]
        assert c["figure"] in {"2", "3", "4"}
        assert isinstance(c["claim"], str) and c["claim"]
        assert isinstance(c["quantity"], str) and c["quantity"]
        assert isinstance(c["holds"], bool)
    assert on_disk["all_hold"] == all(c["holds"] for c in on_disk["claims"])
    assert on_disk["gains"] == DEFAULT_GAINS.to_dict()
    assert on_disk["device"]["length"] == 500e-6
    assert on_disk["theory"] == "paper"
    assert on_disk["initial_condition"]["q_f_m"] == 1e-7
    assert {c["figure"] for c in on_disk["claims"]} == {"2", "3", "4"}


def test_datasets_on_disk_are_the_runs(reproduction):
    out, _ = reproduction
    with xr.open_dataset(out / "figure2.nc") as ds2:
        assert json.loads(ds2.attrs["gains"])["omegabar"] == 0.0
        assert ds2.attrs["status"] == "success"
        assert float(ds2.q_f.isel(mode=0, time=0)) == 1e-7
    with xr.open_dataset(out / "figure4_-0.09.nc") as ds4:
        assert json.loads(ds4.attrs["plant"])["perturbation"] == {"length": -0.09}
        assert json.loads(ds4.attrs["gains"]) == DEFAULT_GAINS.to_dict()


# ----------------------------------------------------------------------------------------
# Claims
# ----------------------------------------------------------------------------------------


def test_critical_length_error_between_paper_bounds(reproduction, plant, ctrl):
    _, summary = reproduction
    c = find(summary, "4", "critical")
    crit = c["value"]["critical"]
    assert -0.08 < crit < -0.07
    assert c["holds"] is True
    # independent check: the linearised loop changes stability across the reported value
    assert linearize(plant.perturbed("length", crit + 1e-3), ctrl).max_real < 0
    assert linearize(plant.perturbed("length", crit - 1e-3), ctrl).max_real > 0


def test_figure2_energy_is_constant(reproduction):
    _, summary = reproduction
    c = find(summary, "2", "energy")
    assert c["holds"] is True
    assert 0 <= c["value"] < 1e-6
    assert find(summary, "2", "centre")["holds"] is True


def test_figure3_energy_decays(reproduction):
    out, summary = reproduction
    c = find(summary, "3", "decays toward zero (Fig. 3c)")
    assert c["value"] < 1e-3
    assert c["holds"] is True
    with xr.open_dataset(out / "figure3.nc") as ds3:
        e = ds3.energy.values
        assert e[-1] / e[0] == pytest.approx(c["value"], rel=1e-12)
    assert find(summary, "3", "never increases")["holds"] is True
    assert find(summary, "3", "stable focus")["value"]["real"] < 0


@pytest.mark.parametrize(("dl", "grows"), [(-0.06, False), (-0.07, False), (-0.09, True)])
def test_figure4_growth_rate_signs(reproduction, dl, grows):
    out, summary = reproduction
    c = find(summary, "4", f"l~ = {dl:+.2f}")
    rate, lin = c["value"]["nonlinear"], c["value"]["linearised"]
    assert (rate > 0) is grows
    assert (lin > 0) is grows
    assert c["holds"] is True
    # the envelope rate of the nonlinear run is close to the linearised rate
    assert rate == pytest.approx(lin, rel=0.1)
    with xr.open_dataset(out / f"figure4_{dl:+.2f}.nc") as ds:
        assert envelope_rate(ds, max_amplitude=0.9e-6) == pytest.approx(rate, rel=1e-9)


def test_calibrated_claims_are_marked(reproduction):
    _, summary = reproduction
    bases = {c["claim"]: c["basis"] for c in summary["claims"]}
    assert sum(b == "calibrated" for b in bases.values()) == 4  # three l~ cases and the critical l~
    assert summary["all_independent_hold"] is False  # eq. (34) is not sufficient: an honest failure
    independent_failures = [c for c in summary["claims"] if c["basis"] == "independent" and not c["holds"]]
    assert [c["claim"][:8] for c in independent_failures] == ["eq. (34)"]


def test_summary_lines(reproduction):
    _, summary = reproduction
    lines = main_summary_lines(summary)
    assert len(lines) == len(summary["claims"])
    for line, c in zip(lines, summary["claims"], strict=True):
        assert line.startswith(f"Fig. {c['figure']}: ")
        mark = "-> holds" if c["holds"] else "-> DOES NOT HOLD"
        assert line.endswith(mark if c["basis"] == "independent" else f"{mark} [{c['basis']}]")


# ----------------------------------------------------------------------------------------
# envelope_rate
# ----------------------------------------------------------------------------------------


def synthetic(rate: float, omega: float = 1.1e5, t_end: float = 8e-3, n: int = 4001) -> xr.Dataset:
    t = np.linspace(0.0, t_end, n)
    q = 1e-7 * np.exp(rate * t) * np.sin(omega * t + 0.3)
    return xr.Dataset({"q_f": (("time", "mode"), q[:, None])}, coords={"time": t, "mode": [1]})


@pytest.mark.parametrize("rate", [-2000.0, -500.0, -100.0, 300.0])
def test_envelope_rate_recovers_exponential_rate(rate):
    assert envelope_rate(synthetic(rate)) == pytest.approx(rate, rel=0.02)


def test_envelope_rate_with_amplitude_cap_on_growing_signal():
    ds = synthetic(400.0)
    assert float(np.abs(ds.q_f).max()) > 2e-6  # grows past the cap
    assert envelope_rate(ds, max_amplitude=9e-7) == pytest.approx(400.0, rel=0.02)


def test_envelope_rate_of_constant_amplitude_is_near_zero():
    assert abs(envelope_rate(synthetic(0.0))) < 5.0  # 1/s, vs omega ~ 1e5 rad/s


# ----------------------------------------------------------------------------------------
# run_reproduction (compute) + write_reproduction (files) = reproduce
# ----------------------------------------------------------------------------------------


def test_written_files_are_the_computed_result(reproduction_result):
    out, summary, result = reproduction_result
    assert summary == result.summary(summary["files"])
    assert [c["claim"] for c in summary["claims"]] == [c["claim"] for c in result.claims]
    assert set(result.datasets) == {"figure2", "figure3", *(f"figure4_{d:+.2f}" for d in FIG4_LENGTH_ERRORS)}
    for stem, ds in result.datasets.items():
        name = stem  # figure4_-0.06: the file keeps the sign of the length error
        with xr.open_dataset(out / f"{name}.nc") as back:
            back.load()
            assert back.attrs.pop("Conventions") == CF_CONVENTIONS  # the writer declares it (io.py)
            xr.testing.assert_identical(back, ds)
    assert result.model.n_modes == 1 and result.gains == DEFAULT_GAINS
    assert len(result.fig4_labels) == len(FIG4_LENGTH_ERRORS)


def test_reproduce_is_run_then_write(reproduction_result, tmp_path, monkeypatch):
    """reproduce(out, ...) = write_reproduction(run_reproduction(...), out) (both tested above)."""
    import microbeam.paper.reproduce as rp

    _, summary, result = reproduction_result
    calls = []
    monkeypatch.setattr(rp, "run_reproduction", lambda **kw: calls.append(("run", kw)) or result)
    monkeypatch.setattr(rp, "write_reproduction",
                        lambda res, out, on_write=None: calls.append(("write", res, out)) or summary)
    settings = rp.ReproduceSettings(t_fig2=5e-4)
    gains = DEFAULT_GAINS.replace(epsbar=2.0)
    assert rp.reproduce(tmp_path / "r", settings=settings, gains=gains, progress=False,
                        kinetics="full", nonlinearity="inextensible") is summary
    assert calls == [("run", {"settings": settings, "gains": gains, "progress": False,
                              "kinetics": "full", "nonlinearity": "inextensible"}),
                     ("write", result, tmp_path / "r")]


def test_reproduction_judged_on_the_full_plant():
    """The paper's controller on the full x inextensible plant: its cubic is no longer matched."""
    from microbeam.paper.reproduce import run_reproduction

    res = run_reproduction(kinetics="full", nonlinearity="inextensible")
    by_claim = {c["claim"]: c for c in res.claims}
    energy = by_claim["total energy of the closed loop remains constant (Fig. 2c)"]
    assert not energy["holds"] and 5e-3 < energy["value"] < 5e-2  # 1.2 % against 2e-9 on the paper's plant
    crit = next(c for c in res.claims if c["claim"].startswith("stable for l~ beyond -0.07"))
    assert crit["holds"]
    np.testing.assert_allclose(crit["value"]["critical"], -0.0750013, atol=1e-6)  # linearisation at rest
    s = res.summary()
    assert s["plant"] == {"kinetics": "full", "nonlinearity": "inextensible", "n_modes": 1}
