"""Issue 10, what broke when the CLI was tried as a new user would: one test per failure.

* Ctrl-C exits 130 with one line saying what was kept (the sweep's real-process tests are in
  ``tests/sweep/test_sweep_interrupt.py``);
* one output-path policy for every command, checked before any work starts (exit 2, one line);
* a documented mode limit, and simulations refused when they cannot finish within --max-steps;
* messages that say what happened: an initial state outside (or too large for) the bound,
  ``--max-steps``/``--bound``/``--theory``/``--length-scale`` on ``simulate``;
* units in help texts and tables survive rich markup;
* the small ones: ``--version``, flags without a ``<bool>`` metavar, ``SPEC`` in the usage line,
  confirmations of written files, units of the montecarlo report, clean piped output;
* ``--gains-file`` on every command that takes gain flags.
"""

from __future__ import annotations

import json
import re
import time
from pathlib import Path

import pytest

from microbeam import __version__
from microbeam.model import modes as _modes

MAX_MODES = getattr(_modes, "MAX_MODES", 40)

FAST_SIM = ["--t-end", "2e-4"]


# ------------------------------------------------------------------------------------------------
# 1. Ctrl-C
# ------------------------------------------------------------------------------------------------
def _interrupt(*args, **kwargs):
    raise KeyboardInterrupt


def test_ctrl_c_in_simulate_exits_130_and_says_nothing_was_written(run, tmp_path, monkeypatch,
                                                                    one_line_error):
    monkeypatch.setattr("microbeam.simulate.simulate", _interrupt)
    nc = tmp_path / "r.nc"
    code, _, err = run("simulate", *FAST_SIM, "--out", nc)
    assert code == 130
    one_line_error(err)
    assert "interrupted" in err and "nothing was written" in err
    assert not nc.exists() and list(tmp_path.iterdir()) == []


def test_ctrl_c_in_reproduce_exits_130(run, tmp_path, monkeypatch, one_line_error):
    monkeypatch.setattr("microbeam.paper.reproduce.run_reproduction", _interrupt)
    code, _, err = run("reproduce", "--out", tmp_path / "out")
    assert code == 130
    one_line_error(err)
    assert "interrupted" in err and "nothing was written" in err


def test_ctrl_c_while_writing_lists_the_files_kept(run, tmp_path, monkeypatch, one_line_error):
    """An interrupt after the dataset is written but before the figure: the dataset is kept."""
    def figure_interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr("microbeam.figures.save_figure_as", figure_interrupted)
    nc, png = tmp_path / "r.nc", tmp_path / "r.png"
    code, _, err = run("simulate", *FAST_SIM, "--out", nc, "--plot", png)
    assert code == 130
    one_line_error(err)
    assert f"kept {str(nc)!r}" in err and not png.exists()
    assert [p.name for p in tmp_path.iterdir()] == ["r.nc"]  # no temporary file left


# ------------------------------------------------------------------------------------------------
# 3. Output paths: one policy, checked before any work starts
# ------------------------------------------------------------------------------------------------
@pytest.fixture
def no_work(monkeypatch):
    """Make every computation fail loudly: the path checks must come first."""
    def forbidden(*args, **kwargs):
        raise AssertionError("work started before the output paths were checked")

    for target in ("microbeam.simulate.simulate", "microbeam.paper.reproduce.run_reproduction",
                   "microbeam.robustness.critical_perturbations", "microbeam.robustness.stability_map",
                   "microbeam.sweep.runner.run_sweep"):
        monkeypatch.setattr(target, forbidden)


@pytest.mark.parametrize("argv", [
    ["simulate", "--out", "{ro}/r.nc"],
    ["simulate", "--plot", "{ro}/r.png"],
    ["reproduce", "--out", "{ro}/x"],
    ["robustness", "--param", "length", "--plot", "{ro}/r.png"],
    ["map", "--out", "{ro}/m.nc"],
    ["map", "--plot", "{ro}/m.png"],
    ["sweep", "{spec}", "--store", "{ro}/r.zarr"],
    ["simulate", "--out", "{ro}/new/deeper/r.nc"],
], ids=lambda a: " ".join(a[:1] + a[-2:-1]))
def test_read_only_directory_exits_2_before_work(cli_error, read_only_dir, small_grid_spec, no_work, argv):
    args = [a.replace("{ro}", str(read_only_dir)).replace("{spec}", str(small_grid_spec)) for a in argv]
    cli_error(args, 2, "cannot create files in directory", str(read_only_dir))


@pytest.mark.parametrize(("argv", "fragment"), [
    (["simulate", "--out", "{dir}"], "is an existing directory"),
    (["simulate", "--plot", "{dir}"], "is an existing directory"),
    (["map", "--out", "{dir}"], "is an existing directory"),
    (["robustness", "--param", "length", "--plot", "{dir}"], "is an existing directory"),
    (["reproduce", "--out", "{file}"], "is an existing file"),
    (["sweep", "{spec}", "--store", "{file}"], "is an existing file"),
    (["simulate", "--out", "{file}/r.nc"], "is a file, not a directory"),
    (["simulate", "--plot", "{tmp}/r.xyz"], "has suffix '.xyz'; use one of .png, .pdf, .svg"),
    (["simulate", "--out", "{tmp}/r.png"], "has suffix '.png'; use one of .nc"),
    (["map", "--plot", "{tmp}/m.txt"], "has suffix '.txt'; use one of .png, .pdf, .svg"),
    (["robustness", "--param", "length", "--plot", "{tmp}/r.xyz"], "has suffix '.xyz'"),
    (["simulate", "--out", "{tmp}/same.nc", "--plot", "{tmp}/same.nc"], "has suffix '.nc'"),
], ids=lambda x: x if isinstance(x, str) else " ".join(x[:1] + x[-2:-1]))
def test_bad_output_path_exits_2_before_work(cli_error, tmp_path, small_grid_spec, no_work, argv, fragment):
    (tmp_path / "adir").mkdir()
    (tmp_path / "afile").write_text("x")
    subs = {"{dir}": str(tmp_path / "adir"), "{file}": str(tmp_path / "afile"), "{tmp}": str(tmp_path),
            "{spec}": str(small_grid_spec)}
    args = []
    for a in argv:
        for k, v in subs.items():
            a = a.replace(k, v)
        args.append(a)
    cli_error(args, 2, fragment)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["adir", "afile", "spec.toml"])


def test_unknown_plot_suffix_writes_nothing(cli_error, tmp_path):
    """The issue: --plot r.xyz raised ValueError after r.nc had been written."""
    cli_error(["simulate", *FAST_SIM, "--out", tmp_path / "r.nc", "--plot", tmp_path / "r.xyz"], 2,
              "--plot", "'.xyz'")
    assert list(tmp_path.iterdir()) == []


def test_missing_parent_directories_are_created_by_every_command(run, tmp_path):
    """One policy: like ``mkdir -p``, missing parents of an output are created (docs/cli.md)."""
    nc, png = tmp_path / "a" / "b" / "r.nc", tmp_path / "c" / "r.png"
    code, _, err = run("simulate", *FAST_SIM, "--out", nc, "--plot", png)
    assert code == 0, err
    assert nc.is_file() and png.read_bytes()[:4] == b"\x89PNG"
    rp = tmp_path / "d" / "r.png"
    code, _, err = run("robustness", "--param", "length", "--range", "-0.2", "0.2", "--grid", "21",
                       "--plot", rp)
    assert code == 0, err
    assert rp.read_bytes()[:4] == b"\x89PNG"


# ------------------------------------------------------------------------------------------------
# 4. Mode count
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("argv", [
    ["model", "--modes", str(MAX_MODES + 1)],
    ["model", "--modes", "1000"],
    ["simulate", "--modes", "200"],
    ["robustness", "--param", "length", "--modes", "100"],
    ["montecarlo", "--param", "length=uniform:-0.1:0.1", "--modes", "60"],
    ["spillover", "--max-modes", "61"],
    ["map", "--modes", "41"],
])
def test_mode_count_beyond_the_limit_is_refused_at_once(cli_error, argv):
    t0 = time.perf_counter()
    cli_error(argv, 2, f"exceeds the limit of {MAX_MODES} modes")
    assert time.perf_counter() - t0 < 5.0


@pytest.mark.parametrize("argv", [
    ["robustness", "--param", "length", "--modes", "40"],
    ["map", "--modes", "30", "--grid", "101"],
    ["spillover", "--max-modes", "40"],
])
def test_batches_beyond_the_memory_budget_are_refused_at_once(cli_error, monkeypatch, no_work, argv):
    """Within the mode limit, a batch of plants (a --grid) must also fit in memory (half the machine's;
    1 GB here so that the test does not depend on the machine)."""
    monkeypatch.setattr("microbeam.cli.common.memory_budget", lambda: 2**30)
    cli_error(argv, 2, "GB at once", "more than the budget of 1 GB", "such plants fit")


def test_montecarlo_batches_fit_the_memory_budget(run_json, monkeypatch):
    """Monte Carlo is not refused: it linearises as many plants at once as fit."""
    import microbeam.robustness as rb

    seen = {}
    real = rb.monte_carlo

    def spy(*args, **kwargs):
        seen["chunk"] = kwargs["chunk"]
        return real(*args, **kwargs)

    monkeypatch.setattr("microbeam.cli.common.memory_budget", lambda: 2**20)  # 1 MB: 2 plants of N = 3
    monkeypatch.setattr(rb, "monte_carlo", spy)
    d = run_json("montecarlo", "--param", "length=uniform:-0.1:0.1", "--samples", "5", "--modes", "3")
    assert seen["chunk"] == 2**20 // (6 * 8 * 4**4) and d["n_samples"] == 5


def test_mode_limit_in_a_scenario_file(cli_error, write_file):
    cfg = write_file("[model]\nmodes = 50\n")
    cli_error(["model", "--config", cfg], 2, f"exceeds the limit of {MAX_MODES} modes")


@pytest.mark.parametrize("argv", [
    ["simulate", "--modes", str(MAX_MODES), "--t-end", "1e-2"],
    ["simulate", "--t-end", "100"],
    ["simulate", "--max-steps", "100", "--t-end", "3e-3"],
])
def test_simulation_that_cannot_finish_in_max_steps_is_refused_before_work(cli_error, no_work, argv):
    t0 = time.perf_counter()
    err = cli_error(argv, 2, "needs about", "steps", "--max-steps")
    assert "--t-end" in err
    assert time.perf_counter() - t0 < 5.0


# ------------------------------------------------------------------------------------------------
# 6. Messages that mislead
# ------------------------------------------------------------------------------------------------
def test_initial_state_outside_the_bound_is_refused_before_work(cli_error, no_work):
    err = cli_error(["simulate", "--q-f0", "1e-2"], 2, "initial state is outside the divergence bound",
                    "--q-f0", "--bound")
    assert "check the gains" not in err


def test_initial_state_too_large_for_the_bound_says_so(run, one_line_error):
    """``--q-f0 6e-5`` (20 thicknesses): the hardening beam leaves the bound within a period."""
    code, out, err = run("simulate", "--q-f0", "6e-5", "--json")
    assert code == 4
    one_line_error(err)
    assert "initial state" in err and "too large for the bound" in err and "--bound" in err
    assert "check the gains" not in err and "unstable" not in err
    d = json.loads(out)
    assert d["status"] == "diverged"
    assert 0 < d["t_stop_s"] < 1e-5  # where the integrator stopped
    assert d["t_final_s"] <= d["t_stop_s"]  # the last saved sample
    assert "too large for the bound" in d["message"]


def test_raising_the_bound_lets_the_large_initial_state_run(run_json):
    d = run_json("simulate", "--q-f0", "6e-5", "--bound", "1e5", "--t-end", "5e-5")
    assert d["status"] == "success" and d["t_stop_s"] == pytest.approx(5e-5)


def test_a_stable_linearisation_is_what_clears_the_loop(run, monkeypatch, one_line_error):
    """The "too large for the bound" diagnosis rests on the linearised loop being stable: when the
    linearisation is unstable the engine's diagnosis (an unstable loop) is kept."""
    import microbeam.closed_loop as cl

    real = cl.linearize

    class Unstable:
        def __init__(self, lin):
            self.eigenvalues, self.max_real = lin.eigenvalues, 1.0

    monkeypatch.setattr(cl, "linearize", lambda *a, **k: Unstable(real(*a, **k)))
    code, _, err = run("simulate", "--q-f0", "6e-5")
    assert code == 4
    one_line_error(err)
    assert "unstable" in err and "too large for the bound" not in err


def test_simulate_has_max_steps_bound_theory_and_length_scale(run_json, run):
    d = run_json("simulate", *FAST_SIM, "--theory", "couple-stress", "--length-scale", "1e-6")
    assert d["status"] == "success" and d["theory"] == "couple-stress"
    code, out, err = run("simulate", "--method", "scipy-RK45", "--max-steps", "200", *FAST_SIM, "--json")
    assert code == 4, err
    assert json.loads(out)["status"] == "max_steps"
    assert "maximum number of steps (200)" in err and "--max-steps" in err
    code, out, err = run("simulate", "--max-steps", "0")
    assert code == 2 and "'--max-steps': 0 must be a whole number >= 1" in err


# ------------------------------------------------------------------------------------------------
# 7. Units survive rich markup
# ------------------------------------------------------------------------------------------------
def _commands():
    from microbeam.cli import COMMANDS

    return list(COMMANDS)


@pytest.mark.parametrize("name", _commands())
def test_every_help_shows_its_units(run, name):
    import typer

    from microbeam.cli import app

    code, out, _ = run(name, "--help")
    assert code == 0
    flat = " ".join(out.split())
    cmd = typer.main.get_command(app).commands[name]
    wanted = set()
    for p in cmd.params:
        wanted |= set(re.findall(r"\[[^\]\s]+\]", p.help or ""))
    for u in wanted:
        assert u in flat, (name, u)
    assert "<bool>" not in out  # flags take no value, so they show no metavar


def test_simulate_help_shows_the_horizon_unit(run):
    code, out, _ = run("simulate", "--help")
    assert code == 0 and "Horizon [s]" in " ".join(out.split())


def test_tables_keep_their_units(run):
    code, out, _ = run("model")
    assert code == 0
    for header in ("locked [rad/s]", "locked [Hz]", "free hub [rad/s]", "free hub [Hz]"):
        assert header in out, header
    code, out, _ = run("design")
    assert "eigenvalues [1/s]" in out


# ------------------------------------------------------------------------------------------------
# 8. The small ones
# ------------------------------------------------------------------------------------------------
def test_version(run):
    code, out, _ = run("--version")
    assert code == 0 and out == f"microbeam {__version__}\n"


def test_flag_given_a_value_says_flags_take_none(cli_error):
    cli_error(["model", "--json", "true"], 2, "(true)", "--json takes no value")


def test_sweep_usage_names_spec_plainly(run):
    code, out, _ = run("sweep", "--help")
    assert code == 0
    assert "{spec}" not in out and "SPEC" in out


def test_map_confirms_written_files(run, tmp_path):
    nc, png = tmp_path / "m.nc", tmp_path / "m.png"
    code, out, err = run("map", "--x", "1.6", "1.9", "2", "--y", "0.9", "1.1", "2", "--grid", "21",
                         "--out", nc, "--plot", png)
    assert code == 0, err
    assert f"wrote {nc}" in out and f"wrote {png}" in out
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_montecarlo_prints_the_unit_of_its_key(run):
    code, out, err = run("montecarlo", "--param", "length=uniform:-0.1:0.1", "--samples", "50")
    assert code == 0, err
    assert "rad/s" in out and " 1/s" not in out


TEXT_RUNS = [
    ["--help"],
    ["model", "--help"],
    ["model"],
    ["design"],
    ["simulate", *FAST_SIM],
    ["robustness", "--param", "length", "--grid", "21"],
    ["montecarlo", "--param", "length=uniform:-0.1:0.1", "--samples", "50"],
    ["spillover", "--max-modes", "2", "--no-simulate"],
    ["map", "--x", "1.6", "1.9", "2", "--y", "0.9", "1.1", "2", "--grid", "21"],
]


@pytest.mark.parametrize("argv", TEXT_RUNS, ids=lambda a: " ".join(a[:2]))
def test_piped_text_output_is_clean(run, argv):
    code, out, err = run(*argv)
    assert code == 0, err
    assert out.strip() and out.splitlines()[0].strip(), "output starts with a blank line"
    long = re.findall(r"\d\.\d{9,}|\d{12,}", out)
    assert not long, long  # no 17-digit floats


# ------------------------------------------------------------------------------------------------
# --gains-file on every command with gain flags
# ------------------------------------------------------------------------------------------------
GAIN_COMMANDS = [
    ["design"],
    ["simulate", *FAST_SIM],
    ["robustness", "--param", "length", "--grid", "21"],
    ["montecarlo", "--param", "length=uniform:-0.1:0.1", "--samples", "20"],
    ["spillover", "--max-modes", "2", "--no-simulate"],
    ["map", "--x", "1.6", "1.9", "2", "--y", "0.9", "1.1", "2", "--grid", "21"],
]


@pytest.fixture
def gains_files(tmp_path) -> dict[str, Path]:
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"abar": [1, 3, 1], "epsbar": 1, "omegabar": 0.2}))
    good = tmp_path / "good.json"
    good.write_text(json.dumps({"gains": {"abar": [1, 1.8, 1], "epsbar": 2.0, "omegabar": 0.1}}))
    return {"bad": bad, "good": good}


@pytest.mark.parametrize("argv", GAIN_COMMANDS, ids=lambda a: a[0])
def test_every_gain_command_reads_the_gains_file(run, gains_files, argv):
    code, _, err = run(*argv, "--gains-file", gains_files["bad"])
    assert code == 3, err  # design lists every violated condition, one per line; the others say one
    assert "a1 a3 - a2^2 > 0" in err and "Traceback" not in err


@pytest.mark.parametrize("argv", GAIN_COMMANDS, ids=lambda a: a[0])
def test_gains_file_and_gain_flags_conflict(cli_error, gains_files, argv):
    cli_error([*argv, "--gains-file", gains_files["good"], "--eps", "3"], 2,
              "--gains-file", "--eps", "use one")


def test_gains_file_values_are_used(run_json, gains_files):
    d = run_json("design", "--gains-file", gains_files["good"])
    assert d["gains"] == {"abar": [1.0, 1.8, 1.0], "epsbar": 2.0, "omegabar": 0.1}
    d = run_json("robustness", "--param", "length", "--grid", "21", "--gains-file", gains_files["good"])
    assert d["gains"]["abar"] == [1.0, 1.8, 1.0]


def test_missing_gains_file(cli_error, tmp_path):
    cli_error(["design", "--gains-file", tmp_path / "none.json"], 2, "does not exist", "--gains-file")


# ------------------------------------------------------------------------------------------------
# Every output file is atomic and durable: fsync of the data, rename, fsync of the directory
# ------------------------------------------------------------------------------------------------
def test_outputs_are_fsynced_before_the_rename_and_the_directory_after(run, tmp_path, monkeypatch):
    import os

    events = []
    real_fsync, real_replace = os.fsync, os.replace

    def fsync(fd):
        events.append(("fsync", os.readlink(f"/proc/self/fd/{fd}")))
        real_fsync(fd)

    def replace(src, dst):
        events.append(("replace", str(src), str(dst)))
        real_replace(src, dst)

    monkeypatch.setattr(os, "fsync", fsync)
    monkeypatch.setattr(os, "replace", replace)
    nc = tmp_path / "new" / "r.nc"
    code, _, err = run("simulate", *FAST_SIM, "--out", nc)
    assert code == 0, err
    (k,) = [i for i, e in enumerate(events) if e[0] == "replace" and e[2] == str(nc)]
    tmp = events[k][1]
    assert ("fsync", tmp) in events[:k]  # the data reach the disk before the name does
    assert ("fsync", str(nc.parent)) in events[k + 1:]  # then the new name itself
    assert ("fsync", str(tmp_path)) in events[:k]  # and the directory created for it
