"""The table of bad inputs in docs/cli.md is what the CLI does (``scripts/cli_error_table.py``).

Every case is rerun; its exit status and message must be those of the docs, and every failing
case must say so in one line (``design``'s list of violated conditions excepted, exit 3).
"""

from __future__ import annotations

import importlib
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _script():
    sys.path.insert(0, str(ROOT / "scripts"))
    try:
        return importlib.import_module("cli_error_table")
    finally:
        sys.path.remove(str(ROOT / "scripts"))


def _documented() -> dict[str, tuple[int, str]]:
    rows = {}
    text = (ROOT / "docs" / "cli.md").read_text(encoding="utf-8")
    section = text.split("## Bad inputs and what they give", 1)[1].split("Ctrl-C and ports (", 1)[0]
    for line in section.splitlines():
        if not line.startswith("| ") or line.startswith(("| case", "|---")):
            continue
        cells = [c.strip().replace("\\|", "|") for c in line[2:-2].split(" | ")]
        case, _, code, message = cells
        rows[case] = (int(code), message)
    return rows


@pytest.fixture(scope="module")
def actual():
    return {case: (code, message) for case, _, code, message in _script().table()}


def test_the_table_covers_every_command_and_enough_cases():
    script = _script()
    assert len(script.CASES) >= 20 + 30
    commands = {argv[0] for _, argv in script.CASES}
    from microbeam.cli import COMMANDS

    assert set(COMMANDS) <= commands
    assert set(_documented()) == {case for case, _ in script.CASES}


def test_documented_exit_codes_and_messages_are_what_the_cli_does(actual):
    script = _script()
    doc = _documented()
    for case, (code, message) in actual.items():
        want_code, want_message = doc[case]
        assert code == want_code, (case, code, message)
        if case not in script.MACHINE_DEPENDENT:
            assert message == want_message, (case, message)
        if code not in (0, 3):
            assert message.startswith("microbeam: "), (case, message)
