"""Issue 24, the soft cases of advice, outputs and interrupts: real ``microbeam`` processes where the
case is a command.

* advice names only flags the command has (``spinup`` has no ``--bound``): every outcome message of
  every simulating command, and every ``--flag`` written in a command's own messages;
* ``reproduce`` checks its target files before work, lists the files an interrupt kept, and
  ``--strict`` exits 3 when a claim does not hold;
* a GPU sweep without a GPU leaves no store behind; the resume command after Ctrl-C is shell-quoted;
* Figure 2(c)'s drift is summary.json's (max |E - E0| / E0);
* commands warn, one line before work, above a quarter of the machine's memory.
"""

from __future__ import annotations

import ast
import json
import os
import re
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

CLI = [sys.executable, "-c", "import sys; from microbeam.cli import main; sys.exit(main())"]
ENV = dict(os.environ, NUMBA_NUM_THREADS="1")
ROOT = Path(__file__).resolve().parents[2]


def cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    """Run ``microbeam ARGS`` in a real process."""
    return subprocess.run([*CLI, *map(str, args)], capture_output=True, text=True, cwd=cwd, env=ENV)



def _default_sigint() -> None:
    """The child handles SIGINT like a program started from a shell."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _flags() -> dict[str, set[str]]:
    """Command -> its options."""
    import typer

    from microbeam.cli import app

    group = typer.main.get_command(app)
    return {name: {o for p in c.params for o in (*p.opts, *p.secondary_opts)} | {"--help"}
            for name, c in group.commands.items()}


# --------------------------------------------------------------------------------------------------
# 5. Advice names only the command's flags
# --------------------------------------------------------------------------------------------------
def test_spinup_at_1e308_rad_s_is_refused_before_work_naming_only_its_flags():
    r = cli("spinup", "--omega-s", "1e308", "--t-ramp", "15")
    assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
    assert "--omega-s 1e+308" in r.stderr and "speed of sound" in r.stderr
    assert set(re.findall(r"--[a-z][a-z-]*", r.stderr)) <= _flags()["spinup"]


@pytest.mark.parametrize("command", ["simulate", "spinup", "implement"])
def test_every_outcome_message_names_only_flags_the_command_has(command):
    from microbeam.cli.checks import flag_advice
    from microbeam.integrate.status import Status

    flags = _flags()[command]
    for status in Status.outcomes():
        for initial in (False, True):
            text = status.message(1.0, 2.0, n_accepted=3, max_steps=10, bound=1e3, ymax=2e3, initial=initial)
            line = flag_advice(text, flags)
            assert set(re.findall(r"(?<![\w-])--[a-z][a-z-]*", line)) <= flags, (command, line)
            assert not re.search(r"\b(raise|lower|increase|loosen) (bound|max_steps|rtol|atol)\b", line), line
            assert "\0" not in line and not re.search(r"[,;] *\.|so \.", line), line
            if "--bound" in flags and "bound" in text.split(";")[-1]:
                assert "--bound" in line, line


def test_the_messages_of_each_command_name_only_its_own_flags():
    """Every ``--flag`` in a string of a command's function is one of its options; other strings of the
    module may name the flags of any command of the module (shared helpers). Exceptions: advice that
    sends the user to another command's flag, listed here with the reason."""
    from microbeam.cli import COMMANDS

    flags = _flags()
    elsewhere = {("tune_cmd.py", "--gains-file"): "use the tuned gains with --gains-file of simulate, ...",
                 ("tune_cmd.py", "--a"): "the tuned gains as flags of the other commands",
                 ("tune_cmd.py", "--eps"): "idem", ("tune_cmd.py", "--omega"): "idem",
                 ("__init__.py", "--version"): "the root option"}
    by_function = {f.__name__: name for name, f in COMMANDS.items()}
    every = set().union(*flags.values())
    for path in sorted((ROOT / "src" / "microbeam" / "cli").glob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        commands = [n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name in by_function]
        module_flags = set().union(*(flags[by_function[n.name]] for n in commands)) if commands else every
        owner = {id(c): flags[by_function[f.name]] for f in commands for c in ast.walk(f)}
        for node in ast.walk(tree):
            if isinstance(node, ast.Constant) and isinstance(node.value, str):
                for flag in re.findall(r"(?<![\w-])--[a-z][a-z0-9-]*", node.value):
                    allowed = owner.get(id(node), module_flags)
                    assert flag in allowed or (path.name, flag) in elsewhere, (path.name, node.lineno, flag)


# --------------------------------------------------------------------------------------------------
# 6, 10, 11. reproduce
# --------------------------------------------------------------------------------------------------
def test_reproduce_refuses_a_directory_where_it_writes_a_file_before_work(tmp_path):
    (tmp_path / "o" / "summary.json").mkdir(parents=True)
    r = cli("reproduce", "--out", tmp_path / "o")
    assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
    assert "summary.json' is a directory" in r.stderr and "before" not in r.stdout
    assert [p.name for p in (tmp_path / "o").iterdir()] == ["summary.json"]


def test_every_file_reproduce_writes_is_checked_before_work():
    from microbeam.paper.reproduce import reproduction_file_names

    names = reproduction_file_names()
    assert {"summary.json", "report.html", "MANIFEST.json", "figure2.png", "figure4_-0.06.nc"} <= set(names)
    assert len(names) == len(set(names)) == 6 + 5 + 3


@pytest.mark.slow  # a whole command in a real process
def test_ctrl_c_during_reproduce_lists_the_files_it_wrote(tmp_path):
    out = tmp_path / "o"
    proc = subprocess.Popen([*CLI, "reproduce", "--out", str(out)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=ENV, start_new_session=True,
                            preexec_fn=_default_sigint)
    try:
        deadline = time.monotonic() + 300
        while not (out / "figure2.png").exists():
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline
            time.sleep(0.01)
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    if proc.returncode == 0:
        pytest.skip("the reproduction finished before the interrupt arrived")
    assert proc.returncode == 130, err
    assert err.count("\n") == 1 and "interrupted (Ctrl-C)" in err, err
    assert "nothing was written" not in err and "'figure2.png'" in err and "incomplete" in err, err
    from microbeam.resultset import check_result_set

    assert check_result_set(out)  # not taken for complete


@pytest.mark.slow  # a whole command in a real process
def test_reproduce_strict_exit_status_is_that_of_summary_json(tmp_path):
    """A real run: exit 3 exactly when summary.json says ``all_hold: false`` (whichever it is here)."""
    r = cli("reproduce", "--out", tmp_path / "o", "--strict", "--json")
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert json.loads(r.stdout)["all_hold"] == summary["all_hold"]
    assert r.returncode == (0 if summary["all_hold"] else 3), r.stderr
    if not summary["all_hold"]:
        assert r.stderr.count("\n") == 1 and "--strict:" in r.stderr and "do not hold" in r.stderr


@pytest.mark.parametrize("holds", [True, False])
def test_reproduce_strict_exits_3_exactly_when_a_claim_does_not_hold(run, tmp_path, monkeypatch, holds):
    claims = [{"figure": "2", "claim": "energy conserved", "holds": True, "basis": "independent"},
              {"figure": "4", "claim": "unstable at -9 %", "holds": holds, "basis": "independent"}]
    summary = {"claims": claims, "all_hold": holds, "elapsed_s": 0.0}
    monkeypatch.setattr("microbeam.paper.reproduce.reproduce", lambda *a, **k: summary)
    code, out, err = run("reproduce", "--out", tmp_path / "o", "--strict", "--json")
    assert json.loads(out)["all_hold"] is holds
    if holds:
        assert code == 0 and err == ""
    else:
        assert code == 3 and err.count("\n") == 1 and "1 of 2 claims do not hold" in err, err
        assert "4: unstable at -9 %" in err
    code, _, err = run("reproduce", "--out", tmp_path / "o", "--json")
    assert code == 0, err


# --------------------------------------------------------------------------------------------------
# 7, 9. Sweeps
# --------------------------------------------------------------------------------------------------
@pytest.mark.slow  # a whole command in a real process
def test_a_gpu_sweep_without_a_gpu_leaves_no_store(tmp_path):
    from microbeam.integrate.gpu import gpu_available

    if gpu_available():
        pytest.skip("this machine has a CUDA GPU")
    spec = tmp_path / "g.toml"
    spec.write_text('[sweep]\ndesign = "grid"\nchunk_size = 4\n[horizon]\nperiods = 2\n[solver]\n'
                    'device = "gpu"\n[gains]\nabar2 = { values = [1.9136, 9.0] }\n')
    for extra in ([], ["--device", "gpu"]):
        r = cli("sweep", spec, "--store", tmp_path / "g.zarr", "--no-progress", *extra)
        assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
        assert "needs a CUDA GPU" in r.stderr and "nothing was created" in r.stderr
        assert sorted(p.name for p in tmp_path.iterdir()) == ["g.toml"]


@pytest.mark.slow  # a whole command in a real process
def test_the_resume_command_after_ctrl_c_is_shell_quoted(tmp_path, interruptible_spec_text):
    spec = tmp_path / "my specs" / "kill it.toml"
    spec.parent.mkdir()
    spec.write_text(interruptible_spec_text)
    store = tmp_path / "my stores" / "s.zarr"
    proc = subprocess.Popen([*CLI, "sweep", str(spec), "--store", str(store), "--no-progress"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV,
                            start_new_session=True, preexec_fn=_default_sigint)
    try:
        deadline = time.monotonic() + 120
        commits = store / "chunk_commits" / "c"
        while not (commits.is_dir() and any(f.name.isdigit() for f in commits.iterdir())):
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline
            time.sleep(0.01)
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 130, err
    resume = err.split("resume with: ", 1)[1].strip()[:-1]  # the line ends with "."
    words = shlex.split(resume)
    assert words == ["microbeam", "sweep", str(spec), "--store", str(store), "--resume"]
    again = cli(*words[1:], "--no-progress", "--json")
    assert again.returncode == 0 and json.loads(again.stdout)["complete"], again.stderr


def test_resume_command_quotes_what_the_shell_would_split():
    from microbeam.cli.sweep_cmd import resume_command

    assert resume_command(Path("a b.toml"), Path("s.zarr")) == \
        "microbeam sweep 'a b.toml' --store s.zarr --resume"
    assert resume_command(Path("x.toml"), Path("$HOME;rm")) == \
        "microbeam sweep x.toml --store '$HOME;rm' --resume"


# --------------------------------------------------------------------------------------------------
# 12. Figure 2(c)
# --------------------------------------------------------------------------------------------------
def test_figure_2c_labels_the_drift_summary_json_reports(plant, model):
    from microbeam.control import design_controlled_lagrangian
    from microbeam.control.gains import DEFAULT_GAINS
    from microbeam.figures import plot_response
    from microbeam.paper.measures import energy_drift
    from microbeam.simulate import initial_state, simulate

    ctrl = design_controlled_lagrangian(model, DEFAULT_GAINS.replace(omegabar=0.0))
    ds = simulate(plant, ctrl, initial_state(plant, q_f=1e-7), 2e-4)
    e = ds.energy.values
    fig = plot_response(ds)
    texts = [t.get_text() for t in fig.axes[2].texts if "drift" in t.get_text()]
    assert texts == [f"relative drift max|E - E0|/E0 = {energy_drift(e):.2e}"]
    assert energy_drift(e) == pytest.approx(np.max(np.abs(e - e[0])) / e[0], rel=0, abs=0)


def test_energy_drift_is_the_largest_departure_from_the_start_not_the_range():
    from microbeam.paper.measures import energy_drift

    assert energy_drift([1.0, 1.0 + 2e-10, 1.0 - 3e-10]) == pytest.approx(3e-10)  # max - min: 5e-10
    assert energy_drift([2.0]) == 0.0 and energy_drift([0.0, 0.0]) == 0.0
    assert energy_drift([0.0, 1.0]) == np.inf


# --------------------------------------------------------------------------------------------------
# 14. Size warnings outside sweeps
# --------------------------------------------------------------------------------------------------
def test_an_estimate_above_a_quarter_of_the_memory_warns_in_one_line_before_work(run, monkeypatch):
    import microbeam.robustness as rb

    monkeypatch.setattr("microbeam.sizing.machine_memory", lambda: 4000)  # limit 2000 B, warning above 1000 B
    started = []
    real = rb.monte_carlo

    def spy(*args, **kwargs):
        started.append(True)
        return real(*args, **kwargs)

    monkeypatch.setattr(rb, "monte_carlo", spy)
    code, _, err = run("montecarlo", "--param", "length=uniform:-0.1:0.1", "--samples", "40", "--json")
    assert code == 0, err
    warnings = [ln for ln in err.splitlines() if ln.startswith("microbeam: warning: ")]
    assert len(warnings) == 1 and "of memory" in warnings[0] and "a quarter of this machine's" in warnings[0]
    code, _, err = run("montecarlo", "--param", "length=uniform:-0.1:0.1", "--samples", "3", "--json")
    assert code == 0 and "warning" not in err, err


def test_warn_memory_threshold():
    from microbeam.sizing import WARN_FRACTION, warn_memory

    assert not warn_memory(WARN_FRACTION * 1000, "x", "y", limit=1000)
    assert warn_memory(WARN_FRACTION * 1000 + 1, "x", "y", limit=1000)
