"""Silence a C-level output stream for a moment (PyBullet's C code prints banners on fd 1 and 2)."""
from __future__ import annotations

import os
import sys
from contextlib import contextmanager


@contextmanager
def silenced(stream_name: str):
    """Discard what C code writes to ``sys.__stdout__`` or ``sys.__stderr__`` (by name) inside the block.

    A no-op when the process has no such real stream (e.g. it is captured without a file descriptor).
    """
    stream = getattr(sys, f"__{stream_name}__", None)
    try:
        fd = stream.fileno()
    except (AttributeError, OSError, ValueError):
        yield
        return
    stream.flush()
    saved = os.dup(fd)
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, fd)
        os.close(devnull)
        yield
    finally:
        os.dup2(saved, fd)
        os.close(saved)
