"""``microbeam study`` as a user runs it: real processes, outputs, resume, refusal, Ctrl-C (docs/study.md)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from microbeam.cli.study_cmd import study_exit_status
from microbeam.resultset import MANIFEST, check_result_set

pytestmark = pytest.mark.slow  # whole studies in real processes (.ci/run runs them: pytest -m slow)

CLI = [sys.executable, "-c", "import sys; from microbeam.cli import main; sys.exit(main())"]
ENV = dict(os.environ, NUMBA_NUM_THREADS="1")



def _study(path: Path, out: Path, *extra: str, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([*CLI, "study", str(path), "--out", str(out), "--no-progress", *extra],
                          capture_output=True, text=True, env=ENV, timeout=900, **kw)


@pytest.fixture(scope="module")
def done(tmp_path_factory, small_study_text) -> tuple[Path, Path, subprocess.CompletedProcess]:
    tmp = tmp_path_factory.mktemp("study")
    spec = tmp / "small.toml"
    spec.write_text(small_study_text)
    r = _study(spec, tmp / "out", "--json")
    return spec, tmp / "out", r


def test_a_study_writes_its_answer_and_exits_as_its_verdict(done) -> None:
    _, out, r = done
    study = json.loads((out / "study.json").read_text())
    assert json.loads(r.stdout) == study
    code, _ = study_exit_status(study)
    assert r.returncode == code, r.stderr
    for key in ("gains", "worst_case_decay_rate_1_s", "certified_on", "margins", "peak_torque_N_m",
                "min_sample_rate_hz", "converged", "comparison"):
        assert key in study
    assert set(study["gains"]) == {"abar", "epsbar", "omegabar"}
    on = study["certified_on"]
    assert (on["n_modes"], on["kinetics"], on["sample_rate_hz"]) == (2, "paper", 2e6)
    assert on["delay_s"] == pytest.approx(5e-7)
    names = [row["name"] for row in study["comparison"]["designs"]]
    assert names == ["tuned", "lqr"]
    for f in study["files"]:
        assert (out / f).is_file(), f
    assert (out / "report.html").read_text().startswith("<!DOCTYPE html>")
    assert (out / "comparison.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert study["peak_torque_N_m"] <= 1e-10 * (1 + 1e-9) or "ABOVE" in study["verdict"]
    assert not list(out.rglob("*.tmp*"))
    assert check_result_set(out) == []  # the manifest's digests match every output


def test_a_study_killed_while_rewriting_a_complete_folder_is_never_taken_for_complete(
        tmp_path, small_study_text) -> None:
    spec = tmp_path / "small.toml"
    spec.write_text(small_study_text)
    out = tmp_path / "out"
    assert _study(spec, out).returncode in (0, 3, 4)
    assert check_result_set(out) == []
    # the second run resumes every stage, marks the folder incomplete, then rewrites the outputs
    proc = subprocess.Popen([*CLI, "study", str(spec), "--out", str(out), "--no-progress"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=ENV)
    try:
        deadline = time.monotonic() + 600
        while (out / MANIFEST).is_file() and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.005)
        proc.kill()
        proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    if (out / MANIFEST).is_file():
        pytest.skip("the run finished before the kill arrived")
    problems = check_result_set(out)
    assert problems and "did not finish" in problems[0], problems
    # and the next run completes the set again
    assert _study(spec, out).returncode in (0, 3, 4)
    assert check_result_set(out) == []


def test_a_second_run_continues_from_every_stage(done) -> None:
    spec, out, _ = done
    before = json.loads((out / "study.json").read_text())
    r = _study(spec, out, "--json")
    again = json.loads(r.stdout)
    assert all(s["resumed"] for s in again["stages"].values())
    assert again["gains"] == before["gains"] and again["comparison"] == before["comparison"]


def test_a_changed_study_is_refused_in_the_same_directory(done, tmp_path, small_study_text) -> None:
    _, out, _ = done
    other = tmp_path / "other.toml"
    other.write_text(small_study_text.replace("delay_samples = 1", "delay_samples = 2"))
    r = _study(other, out)
    assert r.returncode == 2, r.stderr
    assert r.stderr.count("\n") == 1 and "belongs to another study" in r.stderr and "--restart" in r.stderr


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def test_ctrl_c_keeps_the_finished_stages_and_the_next_run_goes_on(tmp_path, small_study_text) -> None:
    spec = tmp_path / "small.toml"
    spec.write_text(small_study_text)
    out = tmp_path / "out"
    proc = subprocess.Popen([*CLI, "study", str(spec), "--out", str(out), "--no-progress"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV,
                            start_new_session=True, preexec_fn=_default_sigint)
    try:
        deadline = time.monotonic() + 600
        while not (out / "stages" / "tune.json").is_file():
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "the tune stage did not finish in time"
            time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    if proc.returncode == 0:
        pytest.skip("the study finished before the interrupt arrived")
    assert proc.returncode == 130, err
    assert err.count("\n") == 1, err
    assert err.startswith("microbeam: interrupted (Ctrl-C): kept the finished stages tune"), err
    assert "run the same command again to continue" in err
    r = _study(spec, out, "--json")
    study = json.loads(r.stdout)
    assert study["stages"]["tune"]["resumed"] is True
