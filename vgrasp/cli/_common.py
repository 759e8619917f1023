"""Helpers shared by the CLI modules (the only printing layer)."""
from __future__ import annotations

import json
import sys


def print_json(obj) -> None:
    """Exactly one JSON object on stdout."""
    sys.stdout.write(json.dumps(obj, sort_keys=False) + "\n")


def progress(description: str, enabled: bool = True, unit: str = "frames"):
    """A progress bar with rate and ETA on stderr, on a terminal only; yields ``update(i, n)``.

    The one implementation is :func:`vgrasp.runner.progress.progress_bar`.
    """
    from ..runner.progress import progress_bar

    return progress_bar(description, enabled=enabled, unit=unit)
