"""Errors that the CLI turns into one line on stderr and exit code 2 (no traceback)."""
from __future__ import annotations


class InputError(Exception):
    """Bad user input: a file that is missing, truncated or malformed, an invalid option value.

    The message names the input and the problem, e.g. ``"grab.json.lz: not lz-string base64"``.
    """
