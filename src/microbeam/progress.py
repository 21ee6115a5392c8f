"""One progress bar for every long computation (rich, on stderr or in a notebook).

:func:`progress_bar` is a context manager yielding ``advance(k)``; it is a no-op when disabled, and
when stderr is neither a terminal nor a Jupyter kernel's output, so library calls and piped output
stay clean. In Jupyter the bar is rich's notebook display (it needs ``ipywidgets``; without it the
bar is silently off).
"""

from __future__ import annotations

import importlib.util
from collections.abc import Callable, Iterator
from contextlib import contextmanager

__all__ = ["progress_bar"]


@contextmanager
def progress_bar(
    enabled: bool,
    total: int,
    label: str,
    *,
    completed: int = 0,
    unit: str = "",
    transient: bool = True,
    first_label: str | None = None,
) -> Iterator[Callable[[int], None]]:
    """A rich progress bar on stderr (terminal) or in a notebook; yields ``advance(k)``.

    Parameters
    ----------
    enabled : bool
        Show it (when stderr is a terminal).
    total : int
        Number of items.
    label : str
        Description shown left of the bar.
    completed : int
        Items already done (a resumed run).
    unit : str
        When given, a rate column ``N <unit>/s`` is shown.
    transient : bool
        Remove the bar when done.
    first_label : str, optional
        Description shown until the first item is done (e.g. while the engine compiles), then
        ``label``; no rate is shown before that.

    Yields
    ------
    callable
        ``advance(k)``: ``k`` more items are done.
    """
    if not enabled:
        yield lambda k: None
        return
    from rich.console import Console
    from rich.markup import escape
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        ProgressColumn,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )
    from rich.text import Text

    class RateColumn(ProgressColumn):
        def render(self, task) -> Text:
            speed = task.finished_speed or task.speed
            return Text(f"-- {unit}/s" if not speed else f"{speed:,.0f} {unit}/s")

    console = Console(stderr=True)
    shown = console.is_terminal or (console.is_jupyter and importlib.util.find_spec("ipywidgets") is not None)
    columns = [TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn()]
    if unit:
        columns.append(RateColumn())
    columns += [TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn()]
    with Progress(*columns, console=console, transient=transient, disable=not shown) as bar:
        task = bar.add_task(escape(first_label or label), total=total, completed=completed)
        state = {"first": first_label is not None}

        def advance(k: int) -> None:
            if state["first"]:
                state["first"] = False
                bar.update(task, description=escape(label))
            bar.advance(task, k)

        yield advance
