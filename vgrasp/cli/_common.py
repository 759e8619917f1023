"""Helpers shared by the CLI modules (the only printing layer)."""
from __future__ import annotations

import json
import sys
from contextlib import contextmanager


def print_json(obj) -> None:
    """Exactly one JSON object on stdout."""
    sys.stdout.write(json.dumps(obj, sort_keys=False) + "\n")


@contextmanager
def progress(description: str, enabled: bool = True):
    """A rich progress bar on stderr (rate and ETA) when stderr is a terminal; yields ``update(i, n)``."""
    if not enabled or not sys.stderr.isatty():
        yield lambda i, n: None
        return
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn
    from rich.console import Console

    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                  TimeRemainingColumn(),
                  console=Console(stderr=True), transient=True) as bar:
        task = bar.add_task(description, total=None)

        def update(i, n):
            bar.update(task, completed=i, total=n)

        yield update
