"""A ``(done, total)`` progress callback drawn as a rich bar with rate and ETA — on a terminal only.

For the batch CLIs (``vgrasp sweep``, ``vgrasp shoot``)::

    with progress_bar("sweep", enabled=not args.json) as update:
        run_tasks(store, tasks, executor, progress=update)

The bar goes to stderr and only when stderr is a terminal; otherwise (a pipe, a file, CI, or
``enabled=False`` for ``--json``) the callback does nothing, so stdout stays exactly one JSON object.
The bar is transient (erased when done). Rate and ETA count only tasks computed in this session:
tasks already finished by an earlier, interrupted run are the bar's starting point, not a burst.
"""
from __future__ import annotations

import sys
from contextlib import contextmanager
from typing import Callable, Iterator

#: Seconds of history rich averages the rate over: long enough to smooth batches finishing in
#: bursts of one per worker, short enough to follow a change of pace.
RATE_WINDOW_S = 30.0


def _columns(unit: str):
    from rich.progress import (BarColumn, MofNCompleteColumn, ProgressColumn, TextColumn,
                               TimeElapsedColumn, TimeRemainingColumn)
    from rich.text import Text

    class RateColumn(ProgressColumn):
        """Tasks per second (or seconds per task when slower than one a second)."""

        def render(self, task):
            speed = task.finished_speed or task.speed
            if not speed:
                return Text(f"– {unit}/s", style="progress.data.speed")
            if speed >= 1.0:
                return Text(f"{speed:.1f} {unit}/s", style="progress.data.speed")
            return Text(f"{1.0 / speed:.1f} s/{unit[:-1] if unit.endswith('s') else unit}",
                        style="progress.data.speed")

    return (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), RateColumn(),
            TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn())


@contextmanager
def progress_bar(description: str, *, enabled: bool = True, console=None,
                 unit: str = "tasks") -> Iterator[Callable[[int, int], None]]:
    """Yield an ``update(done, total)`` callback drawing a progress bar.

    Parameters
    ----------
    description : str
        Shown left of the bar.
    enabled : bool
        False (e.g. ``--json``) gives a callback that does nothing.
    console : rich.console.Console, optional
        Where to draw; default a stderr console. Nothing is drawn unless it is a terminal.
    unit : str
        Plural noun for the rate, e.g. ``"tasks"`` → ``"12.3 tasks/s"``.
    """
    if not enabled:
        yield _noop
        return
    from rich.console import Console
    from rich.progress import Progress

    console = console if console is not None else Console(file=sys.stderr)
    if not console.is_terminal:
        yield _noop
        return
    with Progress(*_columns(unit), console=console, transient=True,
                  speed_estimate_period=RATE_WINDOW_S) as bar:
        state: dict = {}

        def update(done: int, total: int) -> None:
            if "task" not in state:  # start at what was already done, so it is not counted as rate
                state["task"] = bar.add_task(description, total=total, completed=done)
            else:
                bar.update(state["task"], completed=done, total=total)

        yield update


def _noop(done: int, total: int) -> None:
    return None


__all__ = ["progress_bar", "RATE_WINDOW_S"]
