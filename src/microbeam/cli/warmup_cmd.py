"""``microbeam warm-up``: compile every engine form into numba's cache (:mod:`microbeam.warmup`).

For a machine or an image: after it, no command compiles (``NUMBA_CACHE_DIR`` decides where
the cache lives). A progress bar shows the forms on a terminal; ``--json`` prints the CPU
seconds of each form.
"""

from __future__ import annotations

from typing import Annotated

import typer

from microbeam.cli.common import JsonOpt, print_json, say

__all__ = ["warmup_cmd"]


def warmup_cmd(
    forms: Annotated[
        list[str] | None,
        typer.Option("--form", help="An engine form to compile (repeat; default all), e.g. "
                     "scalar-dop853/general."),
    ] = None,
    as_json: JsonOpt = False,
) -> None:
    """Compile every engine form (scalar, batched, fixed-step and hybrid; each plant form) into the cache."""
    from microbeam.progress import progress_bar
    from microbeam.warmup import ENGINE_FORMS, warm_up

    chosen = tuple(forms) if forms else ENGINE_FORMS
    with progress_bar(not as_json, len(chosen), "compiling engine forms") as advance:
        cpu = warm_up(chosen, progress=lambda form, s: advance(1))
    if as_json:
        print_json({"cpu_s": cpu})
    else:
        for form, s in cpu.items():
            say(f"{form:>24}: {s:.1f} s CPU")
