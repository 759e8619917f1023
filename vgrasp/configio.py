"""One way to declare, validate and load every config in the project.

A config is a frozen dataclass that inherits :class:`Config` and declares each field with a typed
helper that carries its range::

    @dataclass(frozen=True)
    class Protocol(Config):
        what = "protocol"                                   # names the table in error messages

        # 0.1 s: where the value comes from (paper, measurement, convention)
        close_s: float = number(0.1, gt=0, unit="s")
        axes: str = text("xyz", check=_distinct_axes)
        iterations: int = integer(50, ge=1, le=1000)
        squeeze: Squeeze = table(Squeeze)                   # a nested [squeeze] table

Constructing one validates every declared field (converting ints to floats, lists to tuples, nested
mappings to their config class) before the class's own ``__post_init__``, which is left for checks
that tie several fields together. :meth:`Config.from_dict` refuses unknown keys by name and
:meth:`Config.from_toml` reads a file; every failure is one :class:`ConfigError` whose text is one
line naming the file, the table and the key::

    shoot.toml: [engine] unknown grasp config keys ['anglez']; allowed: ['alpha', ...]
    g1.toml: angle_deg must be in (0, 180) degrees, got 180.0

:class:`ConfigError` is an :class:`~vgrasp.errors.InputError` (the CLI prints it as that one line
with exit code 2) and a ``ValueError`` for library callers. Fields declared without a helper are
accepted as given (validate them in ``__post_init__``).
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import MISSING, dataclass, field, fields
from pathlib import Path
from typing import Any, Callable, Mapping

from .errors import InputError

#: Key of the dataclass field metadata that holds a field's :class:`Spec`.
SPEC_KEY = "vgrasp.configio"


class ConfigError(InputError, ValueError):
    """A config that cannot be read, is not TOML, or holds unknown keys or invalid values.

    ``reason`` names the key; ``table`` is the dotted path of the nested table it sits in (``()`` at
    the top level); ``path`` the file, once known. ``str()`` joins them into one line.
    """

    def __init__(self, reason: str, *, table: tuple[str, ...] = (), path: str | None = None):
        self.reason, self.table, self.path = str(reason), tuple(table), path
        super().__init__(str(self))

    def __str__(self) -> str:
        where = f"[{'.'.join(self.table)}] " if self.table else ""
        head = f"{self.path}: " if self.path else ""
        return f"{head}{where}{self.reason}"

    def within(self, name: str) -> "ConfigError":
        """The same error one table further out (``name`` is the key of the table it came from)."""
        return ConfigError(self.reason, table=(name, *self.table), path=self.path)

    def at(self, path) -> "ConfigError":
        """The same error naming ``path`` (kept when it already names a file: no path repeated)."""
        return self if self.path is not None else ConfigError(self.reason, table=self.table, path=str(path))


def as_config_error(exc: Exception) -> ConfigError:
    """``exc`` as a :class:`ConfigError` (``ValueError`` / ``TypeError`` text kept)."""
    return exc if isinstance(exc, ConfigError) else ConfigError(str(exc))


# -- field specs ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class Spec:
    """How one field is validated: ``convert(value, name) -> value`` raising ``ValueError``."""

    convert: Callable[[Any, str], Any]
    optional: bool = False

    def __call__(self, value, name: str):
        if value is None and self.optional:
            return None
        return self.convert(value, name)


def _field(default, convert, *, optional=False, factory=None):
    meta = {SPEC_KEY: Spec(convert, optional)}
    if factory is not None:
        return field(default_factory=factory, metadata=meta)
    return field(default=default, metadata=meta)


def _bounds_text(gt, ge, lt, le, unit: str) -> str:
    u = f" {unit}" if unit else ""
    if (gt is not None or ge is not None) and (lt is not None or le is not None):
        lo, hi = (gt, "(") if gt is not None else (ge, "[")
        top, close = (lt, ")") if lt is not None else (le, "]")
        return f"in {hi}{lo:g}, {top:g}{close}{u}"
    parts = [f"{op} {v:g}{u}" for op, v in ((">", gt), (">=", ge), ("<", lt), ("<=", le)) if v is not None]
    return " and ".join(parts)


def check_number(value, name: str, *, gt=None, ge=None, lt=None, le=None, unit: str = "") -> float:
    """``value`` as a finite float within the bounds, else ``ValueError`` quoting it."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{name} must be a number, got {value!r:.60}")
    v = float(value)
    if not math.isfinite(v):
        raise ConfigError(f"{name} must be finite, got {v}")
    if ((gt is not None and not v > gt) or (ge is not None and not v >= ge)
            or (lt is not None and not v < lt) or (le is not None and not v <= le)):
        raise ConfigError(f"{name} must be {_bounds_text(gt, ge, lt, le, unit)}, got {value!r}")
    return v


def check_integer(value, name: str, *, ge=None, le=None) -> int:
    """``value`` as an int (not a bool, not a float) within the bounds."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise ConfigError(f"{name} must be an integer, got {value!r:.60}")
    if (ge is not None and value < ge) or (le is not None and value > le):
        raise ConfigError(f"{name} must be an integer {_bounds_text(None, ge, None, le, '')}, got {value!r}")
    return value


def number(default=MISSING, *, gt=None, ge=None, lt=None, le=None, unit: str = "", optional: bool = False):
    """A finite float field (ints accepted) with optional bounds; ``optional`` also accepts ``None``."""
    return _field(default, lambda v, n: check_number(v, n, gt=gt, ge=ge, lt=lt, le=le, unit=unit),
                  optional=optional)


def integer(default=MISSING, *, ge=None, le=None, optional: bool = False):
    """An integer field with optional bounds."""
    return _field(default, lambda v, n: check_integer(v, n, ge=ge, le=le), optional=optional)


def _flag(value, name):
    if not isinstance(value, bool):
        raise ConfigError(f"{name} must be true or false, got {value!r:.60}")
    return value


def flag(default=MISSING):
    """A boolean field (``true`` / ``false`` in TOML; 0 and 1 are refused)."""
    return _field(default, _flag)


def choice(default=MISSING, options=(), *, optional: bool = False):
    """A string field that must be one of ``options``."""
    opts = tuple(options)

    def convert(v, n):
        if v not in opts:
            raise ConfigError(f"{n} must be one of {list(opts)}, got {v!r:.60}")
        return v

    return _field(default, convert, optional=optional)


def text(default=MISSING, *, check: Callable[[str, str], Any] | None = None, optional: bool = False):
    """A non-empty string field; ``check(value, name)`` may refuse more (raising ``ValueError``)."""

    def convert(v, n):
        if not isinstance(v, str) or not v:
            raise ConfigError(f"{n} must be a non-empty string, got {v!r:.60}")
        if check is not None:
            check(v, n)
        return v

    return _field(default, convert, optional=optional)


def vector(default=MISSING, n: int = 3, *, optional: bool = False):
    """A tuple of ``n`` finite floats (a TOML array)."""

    def convert(v, name):
        if isinstance(v, (str, bytes, Mapping)) or not hasattr(v, "__len__") or len(v) != n:
            raise ConfigError(f"{name} must be {n} numbers, got {v!r:.60}")
        try:
            return tuple(check_number(x, name) for x in v)
        except ConfigError:
            raise ConfigError(f"{name} must be {n} finite numbers, got {list(v)!r:.60}") from None

    return _field(default, convert, optional=optional)


def numbers(default=MISSING, *, gt=None, ge=None, lt=None, le=None, unit: str = "", distinct: bool = False):
    """A non-empty tuple of bounded floats (a single number is taken as one entry)."""

    def convert(v, name):
        seq = (v,) if isinstance(v, (int, float)) and not isinstance(v, bool) else v
        if isinstance(seq, (str, bytes, Mapping)) or not hasattr(seq, "__iter__"):
            raise ConfigError(f"{name} must be a list of numbers, got {v!r:.60}")
        out = tuple(check_number(x, f"{name} entries", gt=gt, ge=ge, lt=lt, le=le, unit=unit) for x in seq)
        if not out:
            raise ConfigError(f"{name} must not be empty")
        if distinct and len(set(out)) != len(out):
            raise ConfigError(f"{name} entries must be distinct, got {list(out)}")
        return out

    return _field(default, convert)


def choices(default=MISSING, options=(), *, distinct: bool = True):
    """A non-empty tuple of values of ``options`` (a single string is taken as one entry)."""
    opts = tuple(options)

    def convert(v, name):
        seq = (v,) if isinstance(v, str) else tuple(v) if hasattr(v, "__iter__") else None
        if not seq or any(x not in opts for x in seq) or (distinct and len(set(seq)) != len(seq)):
            raise ConfigError(f"{name} must be a non-empty list of {'distinct ' if distinct else ''}values of "
                              f"{list(opts)}, got {v!r:.80}")
        return seq

    return _field(default, convert)


def custom(default=MISSING, convert: Callable[[Any, str], Any] = None, *, factory=None, optional: bool = False):
    """A field checked by ``convert(value, name) -> value`` (raising ``ValueError`` naming ``name``)."""
    return _field(default, convert, factory=factory, optional=optional)


def _build_table(cls, value, name):
    if isinstance(value, cls):
        return value
    if not isinstance(value, Mapping):
        raise ConfigError(f"{name} must be a table of {cls.what or cls.__name__} settings, got {value!r:.60}")
    try:
        return cls.from_dict(value)
    except ConfigError as exc:
        raise exc.within(name) from None


def table(cls, *, optional: bool = False, default=MISSING):
    """A nested config (a TOML table) of the :class:`Config` subclass ``cls``; default ``cls()``."""
    if default is MISSING:
        return _field(None, lambda v, n: _build_table(cls, v, n), factory=cls, optional=optional)
    return _field(default, lambda v, n: _build_table(cls, v, n), optional=optional)


def _plain(key: str) -> bool:
    """A key that prints as itself on one line (else it is quoted in messages)."""
    return key.replace("-", "_").replace(".", "_").isidentifier()


def tables(cls, *, key: Callable[[Any, str], Any] | None = None):
    """A mapping of names to nested configs of ``cls`` (``[materials.rubber]``-style tables); default ``{}``."""

    def convert(v, name):
        if not isinstance(v, Mapping):
            raise ConfigError(f"{name} must be a table of named {cls.what or cls.__name__} tables, got {v!r:.60}")
        out = {}
        for k, sub in v.items():
            if not isinstance(k, str) or not k:
                raise ConfigError(f"{name} names must be non-empty strings, got {k!r:.40}")
            if key is not None:
                key(k, name)
            out[k] = _build_table(cls, sub, f"{name}.{k}" if _plain(k) else f"{name}.{k!r}")
        return out

    return _field(None, convert, factory=dict)


# -- the config base -----------------------------------------------------------------------------
def validate_fields(obj) -> None:
    """Validate and convert every declared field of the dataclass ``obj`` in place."""
    for f in fields(obj):
        spec = f.metadata.get(SPEC_KEY)
        if spec is None:
            continue
        value = getattr(obj, f.name)
        new = spec(value, f.name)
        if new is not value:
            object.__setattr__(obj, f.name, new)


class Config:
    """Base of every config dataclass (declare it ``@dataclass(frozen=True)``).

    ``what`` names the config in error messages ("unknown grasp config keys …"). A subclass's own
    ``__post_init__`` runs after the declared fields are validated.
    """

    what: str = ""

    def __init_subclass__(cls, **kw):
        super().__init_subclass__(**kw)
        own = cls.__dict__.get("__post_init__")
        if own is not None and not getattr(own, "_validates_fields", False):
            def __post_init__(self, _own=own):
                validate_fields(self)
                try:
                    _own(self)
                except ValueError as exc:
                    raise as_config_error(exc) from None

            __post_init__._validates_fields = True
            __post_init__.__doc__ = own.__doc__
            cls.__post_init__ = __post_init__

    def __post_init__(self):
        validate_fields(self)

    __post_init__._validates_fields = True

    @classmethod
    def keys(cls) -> list[str]:
        """The keys a table of this config may hold."""
        return sorted(f.name for f in fields(cls) if f.init)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]):
        """Build from a mapping (as read from TOML); unknown keys are refused by name."""
        if not isinstance(data, Mapping):
            raise ConfigError(f"{cls.what or cls.__name__} must be a table, got {data!r:.60}")
        what = cls.what or cls.__name__
        values = known_keys(cls, data, what)
        missing = sorted(f.name for f in fields(cls) if f.init and f.name not in values
                         and f.default is MISSING and f.default_factory is MISSING)
        if missing:
            raise ConfigError(f"missing {what} keys {missing}")
        try:
            return cls(**values)
        except ValueError as exc:
            raise as_config_error(exc) from None

    @classmethod
    def from_toml(cls, path, section: str | None = None):
        """Read ``path`` (its ``[section]`` table when given and present) with :meth:`from_dict`."""
        return load(path, cls.from_dict, section=section, what=f"{cls.what or cls.__name__}")


# -- files ---------------------------------------------------------------------------------------
def one_line_text(exc: BaseException, limit: int = 120) -> str:
    """An exception's message on one line, cut to ``limit`` characters."""
    text = " ".join(str(exc).split())
    return text if len(text) <= limit else text[:limit - 1] + "…"


def read_toml(path, what: str = "config") -> dict:
    """The parsed TOML document at ``path``."""
    p = Path(path)
    try:
        with p.open("rb") as fh:
            return tomllib.load(fh)
    except OSError as exc:
        raise ConfigError(f"cannot read {what} ({exc.strerror or exc})", path=str(p)) from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"not valid TOML ({exc})", path=str(p)) from None
    except UnicodeDecodeError:
        raise ConfigError(f"not a {what} TOML file (not UTF-8 text)", path=str(p)) from None
    except ValueError as exc:  # e.g. an integer beyond Python's 4300-digit conversion limit
        raise ConfigError(f"not a usable {what} TOML file ({one_line_text(exc)})", path=str(p)) from None


def known_keys(cls, data: Mapping[str, Any], what: str | None = None) -> dict:
    """``data`` as a dict after refusing keys that are not fields of the dataclass ``cls``."""
    names = {f.name for f in fields(cls) if f.init}
    unknown = sorted(set(data) - names)
    if unknown:
        raise ConfigError(f"unknown {what or cls.__name__} keys {unknown}; allowed: {sorted(names)}")
    return dict(data)


def load(path, build, section: str | None = None, what: str = "config"):
    """Read ``path``, take its ``[section]`` table when present (else the top level), and ``build`` it.

    ``build`` is a callable ``mapping -> config``; its ``ValueError`` / ``TypeError`` become one
    :class:`ConfigError` naming the file once.
    """
    data = read_toml(path, what)
    if section is not None and isinstance(data.get(section), dict):
        data = data[section]
    try:
        return build(data)
    except (TypeError, ValueError) as exc:
        raise as_config_error(exc).at(path) from None
