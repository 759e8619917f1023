"""The one policy every ``vgrasp`` command follows for bad input, outputs, seeds and hands.

* **Errors**: bad input is one line on stderr, ``vgrasp COMMAND: error: ...``, and exit code 2; no
  traceback. Argument errors go through :class:`Parser` (argparse's two-line usage + error becomes
  that one line); everything else is an :class:`~vgrasp.errors.InputError` (or an ``OSError`` of an
  output) caught in :func:`vgrasp.cli.main`. A closed pipe (``vgrasp ... | head``) exits quietly.
* **Arguments**: shared flags are added by the ``add_*`` helpers so they have one name, one type
  and one meaning everywhere (the README's flag table lists them); numbers use the argument types
  :func:`seed`, :func:`count`, :func:`number`; input files :func:`input_file` (checked while
  parsing: a missing file is exit 2 before anything runs).
* **Hands**: ``--hand SIDE`` naming a hand the recording does not have is refused
  (:func:`check_hand`); no figure is ever computed from zero frames.
* **Outputs**: ``--out`` is checked writable before any work (:func:`out_dir`, :func:`out_file`).
  A folder must be empty, or hold an earlier output of the same command (its files, listed in
  ``.vgrasp-out.json``, are replaced as a whole: no stale file survives), or — for a resumable
  command — its own run store; anything else is refused unless ``--fresh`` clears it (when the
  command finishes, so a run that fails or is interrupted leaves the folder as it was; a resumable
  command's folder is cleared at the start, as its new run store is written there). Results are
  written into a staging folder (a ``*.partial*`` file) and moved into place when the command
  finishes, so a failed run leaves nothing behind and an interrupted one says what it left.

Library code never prints; this module is part of the CLI layer and only raises.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import tempfile
from pathlib import Path
from typing import Callable, Iterable, Sequence

from ..errors import InputError

#: The marker file an output folder gets: which command wrote it and which files are its own.
MARKER = ".vgrasp-out.json"
#: Staging folder inside an output folder while a command runs (moved into place at the end), one per
#: process (``.vgrasp-partial-<pid>``), so a second command on the same folder never removes the
#: first one's; a staging folder whose process is gone was left by a killed run and is removed.
STAGING = ".vgrasp-partial"
#: The run store of resumable commands (:mod:`vgrasp.runner.store`); a folder holding one is a run.
RUN_STORE_FILES = ("results.sqlite", "results.sqlite-wal", "results.sqlite-shm", "results.sqlite.lock")
#: How many entries of a refused folder the error line names.
SHOW_ENTRIES = 3
#: Exit codes: bad input, interrupted (128 + SIGINT), stdout closed (128 + SIGPIPE, as Unix tools).
EXIT_INPUT, EXIT_INTERRUPTED, EXIT_PIPE = 2, 130, 141
SIDES = ("right", "left")


# -- errors ---------------------------------------------------------------------------------------
class UsageError(InputError):
    """A command line argparse refused (unknown flag, bad type, missing argument); ``prog`` names the
    (sub)command, e.g. ``"vgrasp render grasps"``."""

    def __init__(self, prog: str, message: str):
        super().__init__(message)
        self.prog = prog


class Parser(argparse.ArgumentParser):
    """argparse with the policy's error: one line, raised (so :func:`vgrasp.cli.main` prints it and
    returns 2, also when called in-process), never the usage block."""

    def error(self, message: str):  # noqa: D401 - argparse API
        raise UsageError(self.prog, f"{message} (see {self.prog} --help)")


def one_line(text: str) -> str:
    """An error message as one line (embedded newlines joined with '; ')."""
    parts = [p.strip() for p in str(text).splitlines() if p.strip()]
    return "; ".join(parts) or "unknown error"


# -- argument types -------------------------------------------------------------------------------
def _int(text: str) -> int:
    try:
        return int(str(text).strip(), 10)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None


def seed(text: str) -> int:
    """A random seed: a non-negative integer (the one rule of every command)."""
    v = _int(text)
    if v < 0:
        raise argparse.ArgumentTypeError(f"a seed must be a non-negative integer, got {text}")
    return v


def count(minimum: int = 1, maximum: int | None = None) -> Callable[[str], int]:
    """An integer in ``[minimum, maximum]`` (e.g. trials, candidates, frames)."""

    def parse(text: str) -> int:
        v = _int(text)
        if v < minimum or (maximum is not None and v > maximum):
            rng = f">= {minimum}" if maximum is None else f"in [{minimum}, {maximum}]"
            raise argparse.ArgumentTypeError(f"must be an integer {rng}, got {text}")
        return v

    parse.__name__ = "integer"  # argparse names the type in its messages
    return parse


def number(minimum: float | None = None, maximum: float | None = None, *, open_min: bool = False,
           open_max: bool = False) -> Callable[[str], float]:
    """A finite float within the bounds (``open_*``: the bound itself excluded)."""

    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
        bad = not math.isfinite(v)
        if minimum is not None:
            bad |= v <= minimum if open_min else v < minimum
        if maximum is not None:
            bad |= v >= maximum if open_max else v > maximum
        if bad:
            lo = "" if minimum is None else f"{'>' if open_min else '>='} {minimum:g}"
            hi = "" if maximum is None else f"{'<' if open_max else '<='} {maximum:g}"
            rng = " and ".join(x for x in (lo, hi) if x)
            raise argparse.ArgumentTypeError(f"must be a finite number{' ' + rng if rng else ''}, got {text}")
        return v

    parse.__name__ = "number"
    return parse


def input_file(text: str) -> str:
    """An input file that exists and is a readable file (checked while parsing)."""
    p = Path(text).expanduser()
    if not p.exists():
        raise argparse.ArgumentTypeError(f"{text}: no such file")
    if p.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: is a folder, not a file")
    if not os.access(p, os.R_OK):
        raise argparse.ArgumentTypeError(f"{text}: cannot read (permission denied)")
    return text


# -- shared flags (one name, one meaning) -----------------------------------------------------------
def add_json(p: argparse.ArgumentParser, what: str = "") -> None:
    p.add_argument("--json", action="store_true", help="print exactly one JSON object" + (f" {what}" if what else ""))


def add_seed(p: argparse.ArgumentParser, default: int | None = 0, what: str = "RNG seed") -> None:
    d = "" if default is None else f" (default {default})"
    p.add_argument("--seed", type=seed, default=default, metavar="N", help=f"{what}, a non-negative integer{d}")


def add_hands_collide(p: argparse.ArgumentParser) -> None:
    """``--hands-collide``: the two physics hands collide with each other (``SimConfig.hands_collide``)."""
    p.add_argument("--hands-collide", action="store_true",
                   help="let the two physics hands collide with each other (default: they pass through each "
                        "other and collide only with objects and the table, as Ultraleap's Physical Hands do; "
                        "docs/sessions.md)")


def add_hand(p: argparse.ArgumentParser, default: str | None = None, what: str = "") -> None:
    """``--hand right|left``; ``what`` replaces the whole help text."""
    d = f"default {default}" if default else "default: every hand the recording has"
    p.add_argument("--hand", choices=SIDES, default=default,
                   help=what or f"only this hand; a hand the recording does not have is an error ({d})")


def add_config(p: argparse.ArgumentParser, what: str, presets: Sequence[str] = ()) -> None:
    """``--config TOML``; with ``presets`` also one of those names (a file of that name wins)."""
    if not presets:
        p.add_argument("--config", metavar="TOML", type=input_file, help=f"{what} TOML file (unknown keys refused)")
        return
    names = tuple(presets)

    def file_or_preset(text: str) -> str:
        return text if text in names and not Path(text).exists() else input_file(text)

    p.add_argument("--config", metavar="TOML|NAME", type=file_or_preset,
                   help=f"{what} TOML file (unknown keys refused) or a preset name: {', '.join(names)}")


def add_out_dir(p: argparse.ArgumentParser, default: str | None, what: str, *, resumable: bool = False) -> None:
    """``--out DIR`` and ``--fresh`` with the policy's meaning (module doc)."""
    d = f" (default ./{default})" if default else ""
    again = ("re-running the same command resumes its run there" if resumable else
             "an earlier output of this command there is replaced as a whole")
    p.add_argument("--out", metavar="DIR", default=default, help=f"{what}{d}; {again}; any other non-empty "
                   "folder is refused unless --fresh")
    p.add_argument("--fresh", action="store_true", help="clear --out first (a previous run or other files)")


def add_view(p: argparse.ArgumentParser) -> None:
    """``--view`` and its server flags (docs/view.md): ``--port``, ``--host``, ``--tls-cert``, ``--tls-key``,
    ``--linger``."""
    p.add_argument("--view", action="store_true",
                   help="serve the browser view (prints 'view: URL' as the first stderr line; docs/view.md)")
    p.add_argument("--port", type=count(0, 65535), default=0, metavar="P", help="with --view: the port (0 = a free one)")
    p.add_argument("--host", default="127.0.0.1", metavar="HOST",
                   help="with --view: the address to bind (default 127.0.0.1); any other needs the printed token")
    p.add_argument("--tls-cert", type=input_file, default=None, metavar="PEM",
                   help="with --view: serve HTTPS with this certificate (headset browsers need HTTPS off localhost)")
    p.add_argument("--tls-key", type=input_file, default=None, metavar="PEM", help="with --view: the certificate's key")
    p.add_argument("--linger", type=number(0), default=None, metavar="S",
                   help="with --view: after the run, keep serving its end state S seconds (default: until Ctrl-C "
                        "when stdin and stderr are a terminal and the run did not end by Ctrl-C, else not at all)")


def check_view(args) -> None:
    """The view flags agree: server flags only with ``--view``, a certificate with its key."""
    if not args.view:
        given = [f for f, v in (("--port", args.port), ("--tls-cert", args.tls_cert), ("--tls-key", args.tls_key))
                 if v not in (0, None)] + (["--host"] if args.host != "127.0.0.1" else []) + (
                     ["--linger"] if args.linger is not None else [])
        if given:
            raise InputError(f"{', '.join(given)} need --view")
    if (args.tls_cert is None) != (args.tls_key is None):
        raise InputError("--tls-cert and --tls-key go together, got only " + ("--tls-cert" if args.tls_cert else "--tls-key"))


# -- hands ----------------------------------------------------------------------------------------
def sides_in(frames: Iterable) -> list[str]:
    """The sides (``"right"``, ``"left"``) that appear in ``frames``, in that order."""
    seen = {h.side for fr in frames for h in fr.hands}
    return [s for s in SIDES if s in seen]


def check_hand(frames, side: str | None, source) -> None:
    """Refuse ``--hand side`` when the recording has no such hand, and a recording without frames."""
    frames = list(frames)
    if not frames:
        raise InputError(f"{source}: no valid frames")
    if side is None:
        return
    have = sides_in(frames)
    if side not in have:
        raise InputError(f"{source}: no {side} hand in this recording (it has: {', '.join(have) or 'no hands'}); "
                         f"choose --hand {' or '.join(have) or '...'}")


# -- outputs --------------------------------------------------------------------------------------
_active: list = []  # outputs opened by the running command, finished or undone by vgrasp.cli.main


def _refuse_clear(path: Path) -> None:
    here = Path.cwd().resolve()
    p = path.resolve()
    if p == Path(p.anchor) or p == Path.home().resolve() or p == here or p in here.parents:
        raise InputError(f"{path}: --fresh will not clear the root, the home or the current folder (or a parent of "
                         f"it); choose another --out")


def _remove(entry: Path) -> None:
    """Remove a file, a symlink (not what it points to) or a folder tree."""
    if entry.is_dir() and not entry.is_symlink():
        shutil.rmtree(entry)
    elif entry.exists() or entry.is_symlink():
        entry.unlink()


def _clear(path: Path) -> None:
    for child in path.iterdir():
        _remove(child)


def _mkdirs(path: Path) -> list[Path]:
    """``mkdir -p``; returns the folders it created (outermost first), to remove them on failure."""
    made = []
    p = path
    while not p.exists():
        made.append(p)
        if p.parent == p:
            break
        p = p.parent
    made.reverse()
    for d in made:
        try:
            d.mkdir()
        except FileExistsError:
            pass
        except OSError as exc:
            _rmdirs(made)
            raise InputError(f"{path}: cannot create the folder ({exc.strerror or exc})") from None
    return made


def _rmdirs(made: list[Path]) -> None:
    for d in reversed(made):
        try:
            d.rmdir()
        except OSError:
            pass


def _probe(folder: Path, target) -> None:
    try:
        fd, name = tempfile.mkstemp(prefix=".vgrasp-probe-", dir=folder)
    except OSError as exc:
        raise InputError(f"{target}: cannot write there ({exc.strerror or exc})") from None
    os.close(fd)
    os.unlink(name)


def _own_entry(name: str) -> bool:
    """The policy's own entries of an output folder: the marker and staging folders."""
    return name == MARKER or name.startswith(STAGING)


def _staging_alive(name: str) -> bool:
    """Whether the process that owns staging folder ``name`` (``.vgrasp-partial-<pid>``) still runs."""
    pid = name[len(STAGING) + 1:]
    if not pid.isdigit() or int(pid) == os.getpid():
        return False
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


class OutDir:
    """An output folder under the policy (module doc). Made by :func:`out_dir`.

    Write results with :meth:`file` (a path in the staging folder) or :meth:`write_text`; resumable
    commands write their store directly into :attr:`path`. :meth:`commit` moves the staged files into
    place; without it (an error, an interrupt) the staging folder is removed and so is a folder the
    command created.
    """

    def __init__(self, path, command: str, *, fresh: bool = False, resumable: bool = False):
        self.path = Path(path)
        self.command = command
        self.resumable = resumable
        self.done = False
        self._previous: list[str] = []
        self._clear_at_commit: list[str] = []
        p = self.path
        if p.exists() and not p.is_dir():
            raise InputError(f"{p}: exists and is not a folder; --out needs a folder")
        self._made = _mkdirs(p)
        try:
            _probe(p, p)
            foreign = self._foreign()
            if foreign and not fresh:
                shown = ", ".join(foreign[:SHOW_ENTRIES]) + (", ..." if len(foreign) > SHOW_ENTRIES else "")
                raise InputError(f"{p}: not empty and not an earlier output of `vgrasp {command}` ({len(foreign)} "
                                 f"entries: {shown}); use --fresh to clear it or choose another --out")
            if fresh and any(p.iterdir()):
                _refuse_clear(p)
                if resumable:  # the run store starts afresh now: the command writes its new one here
                    _clear(p)
                else:  # cleared at commit, so a failed or interrupted run leaves the folder as it was
                    self._clear_at_commit = sorted(e.name for e in p.iterdir() if not _own_entry(e.name))
                self._previous = []
            for e in p.iterdir():
                if e.name.startswith(STAGING) and e.is_dir() and not _staging_alive(e.name):
                    shutil.rmtree(e, ignore_errors=True)  # left by a killed run
            self.stage = p / f"{STAGING}-{os.getpid()}"  # this process's own old one was removed above
            self.stage.mkdir()
        except BaseException:
            _rmdirs(self._made)
            raise
        _active.append(self)

    def _foreign(self) -> list[str]:
        """Entries of the folder that are not this command's own earlier output."""
        entries = sorted(e.name for e in self.path.iterdir() if not _own_entry(e.name))
        if not entries:
            return []
        own: set[str] = set()
        try:
            marker = json.loads((self.path / MARKER).read_text())
            if marker.get("command") == self.command:
                self._previous = [str(f) for f in marker.get("files", [])]
                own = {f.split("/")[0] for f in self._previous}
        except (OSError, ValueError, AttributeError):
            pass
        if self.resumable and (self.path / RUN_STORE_FILES[0]).exists():
            own |= set(entries)  # the run's own folder: the store decides whether it resumes
        return [e for e in entries if e not in own]

    def file(self, name: str) -> Path:
        """Where to write the output ``name`` (a relative path) while the command runs."""
        p = self.stage / name
        p.parent.mkdir(parents=True, exist_ok=True)
        return p

    def write_text(self, name: str, text: str) -> Path:
        p = self.file(name)
        p.write_text(text)
        return self.path / name

    def final(self, name: str) -> Path:
        """Where ``name`` will be once committed."""
        return self.path / name

    def commit(self) -> list[Path]:
        """Move the staged files into place (each with an atomic rename), remove the previous output's
        files that were not rewritten, and record the folder's files in the marker.

        A resumable command's folder is its run: its store is written in place (not staged) and its
        marker lists it, so nothing of the previous output is removed — the staged analysis replaces
        its own files, and removing the ones not staged would delete the run store of a finished run
        that is run again."""
        if self.done:
            return []
        staged = sorted(q.relative_to(self.stage).as_posix() for q in self.stage.rglob("*") if q.is_file())
        for name in self._clear_at_commit:  # --fresh: what the folder held before this run
            _remove(self.path / name)
        for name in staged:
            dst = self.path / name
            dst.parent.mkdir(parents=True, exist_ok=True)
            os.replace(self.stage / name, dst)
        for name in () if self.resumable else self._previous:
            if name not in staged:
                q = self.path / name
                if q.is_file():
                    q.unlink()
        shutil.rmtree(self.stage, ignore_errors=True)
        files = staged
        if self.resumable:
            files = sorted(set(files) | {e.name for e in self.path.iterdir() if e.is_file() and e.name != MARKER})
        tmp = self.path / (MARKER + ".tmp")
        tmp.write_text(json.dumps({"command": self.command, "files": files}, indent=1) + "\n")
        os.replace(tmp, self.path / MARKER)
        self.done = True
        if self in _active:
            _active.remove(self)
        return [self.path / f for f in staged]

    def undo(self, interrupted: bool = False) -> str | None:
        """Discard the staged outputs (and a folder this command created, when empty); returns what
        was left, for the interrupt line."""
        if self.done:
            return None
        self.done = True
        if self in _active:
            _active.remove(self)
        n = sum(1 for q in self.stage.rglob("*") if q.is_file()) if self.stage.exists() else 0
        shutil.rmtree(self.stage, ignore_errors=True)
        if self.resumable and (self.path / RUN_STORE_FILES[0]).exists():
            left = f"{self.path}: the run store keeps every finished task; re-run the same command to resume"
        else:
            left = f"{self.path}: unchanged ({n} partial file{'s' if n != 1 else ''} discarded)"
        if self._made and not any(self.path.iterdir()):
            _rmdirs(self._made)
            left = f"{self.path}: not created"
        return left if interrupted else None

    def __enter__(self) -> "OutDir":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.commit()
        # on an exception main() undoes every active output and reports it


class OutFile:
    """An output file under the policy: checked writable before any work, written under a partial
    name (``NAME.partial.SUFFIX``) and renamed into place by :meth:`commit`. Made by :func:`out_file`."""

    def __init__(self, path, *, suffixes: Iterable[str] | None = None, parents: bool = False,
                 keep_partial: bool = False, what: str = "frames"):
        self.path = Path(path)
        self.keep_partial = keep_partial
        self.what = what
        self.done = False
        sfx = tuple(s.lower() for s in suffixes) if suffixes else None
        if sfx is not None and self.path.suffix.lower() not in sfx:
            raise InputError(f"{self.path}: the output must end in {' or '.join(sfx)}, got "
                             f"{self.path.suffix or 'no suffix'}")
        if self.path.is_dir():
            raise InputError(f"{self.path}: is a folder; give a file name")
        parent = self.path.parent
        self._made: list[Path] = []
        if not parent.exists():
            if not parents:
                raise InputError(f"{self.path}: the folder {parent} does not exist")
            self._made = _mkdirs(parent)
        elif not parent.is_dir():
            raise InputError(f"{self.path}: {parent} is not a folder")
        try:
            _probe(parent, self.path)
        except BaseException:
            _rmdirs(self._made)
            raise
        self.partial = parent / f"{self.path.stem}.partial{self.path.suffix}"
        _active.append(self)

    def commit(self) -> Path:
        if not self.done:
            if self.partial.exists():
                os.replace(self.partial, self.path)
            self.done = True
            if self in _active:
                _active.remove(self)
        return self.path

    def undo(self, interrupted: bool = False) -> str | None:
        if self.done:
            return None
        self.done = True
        if self in _active:
            _active.remove(self)
        if interrupted and self.keep_partial and self.partial.exists():
            return f"the cut output is {self.partial} ({self.path} not written)"
        if self.partial.exists():
            self.partial.unlink()
        _rmdirs(self._made)
        return f"{self.path}: not written" if interrupted else None

    def __enter__(self) -> "OutFile":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.commit()


def out_dir(path, command: str, *, fresh: bool = False, resumable: bool = False) -> OutDir | None:
    """The output folder ``path`` of ``vgrasp command``, checked now (None when ``path`` is None)."""
    return None if path is None else OutDir(path, command, fresh=fresh, resumable=resumable)


def out_file(path, *, suffixes: Iterable[str] | None = None, parents: bool = False,
             keep_partial: bool = False) -> OutFile | None:
    """The output file ``path``, checked now (None when ``path`` is None); ``parents``: create missing
    folders (for a command's default path), else a missing folder is an error."""
    return None if path is None else OutFile(path, suffixes=suffixes, parents=parents, keep_partial=keep_partial)


def finish_outputs(interrupted: bool) -> list[str]:
    """Undo every output the command did not commit (main() calls this on any failure); returns
    what an interrupted run left, one phrase per output."""
    notes = []
    for o in list(_active):
        try:
            note = o.undo(interrupted)
        except OSError:
            note = None
        if note:
            notes.append(note)
    _active.clear()
    return notes


__all__ = ["EXIT_INPUT", "EXIT_INTERRUPTED", "EXIT_PIPE", "MARKER", "OutDir", "OutFile", "Parser", "SIDES",
           "STAGING", "UsageError", "add_config", "add_hand", "add_json", "add_out_dir", "add_seed", "check_hand",
           "count", "finish_outputs", "input_file", "number", "one_line", "out_dir", "out_file", "seed", "sides_in"]
