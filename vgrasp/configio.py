"""Reading frozen configs from TOML, with one kind of error for every config in the project.

Every config dataclass is built from a plain mapping (``from_dict``-style) and validated in its own
``__post_init__``; this module only reads the file, picks the table, refuses unknown keys and turns
every failure into a :class:`ConfigError` naming the file — which the CLI prints as one line with
exit code 2 (it is an :class:`~vgrasp.errors.InputError`), and which library callers may also catch
as ``ValueError``.
"""
from __future__ import annotations

import tomllib
from dataclasses import fields
from pathlib import Path
from typing import Any, Mapping

from .errors import InputError


class ConfigError(InputError, ValueError):
    """A config file that cannot be read, is not TOML, or holds unknown keys or invalid values."""


def read_toml(path, what: str = "config") -> dict:
    """The parsed TOML document at ``path``."""
    p = Path(path)
    try:
        with p.open("rb") as fh:
            return tomllib.load(fh)
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read {what} ({exc.strerror or exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p}: not valid TOML ({exc})") from None


def known_keys(cls, data: Mapping[str, Any], what: str | None = None) -> dict:
    """``data`` as a dict after refusing keys that are not fields of the dataclass ``cls``."""
    names = {f.name for f in fields(cls) if f.init}
    unknown = sorted(set(data) - names)
    if unknown:
        raise ConfigError(f"unknown {what or cls.__name__} keys {unknown}; allowed: {sorted(names)}")
    return dict(data)


def load(path, build, section: str | None = None, what: str = "config"):
    """Read ``path``, take its ``[section]`` table when present (else the top level), and ``build`` it.

    ``build`` is a callable ``mapping -> config``; its ``ValueError`` / ``TypeError`` become a
    :class:`ConfigError` prefixed with the file name.
    """
    data = read_toml(path, what)
    if section is not None and isinstance(data.get(section), dict):
        data = data[section]
    try:
        return build(data)
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{path}: {exc}") from None
