"""The ``vgrasp`` command line. The only layer that prints.

Each sub-command lives in its own module in this package and exposes ``register(subparsers)``,
which adds its parser and sets ``func=callable(args) -> int``. Modules are discovered in name order,
so adding a command never touches this file. Every command follows one policy for errors, arguments,
hands and outputs: :mod:`vgrasp.cli.policy`.
"""
from __future__ import annotations

import importlib
import os
import pkgutil
import signal
import sys
import threading

from ..errors import InputError
from . import policy


def build_parser() -> policy.Parser:
    parser = policy.Parser(
        prog="vgrasp",
        description="Physics-based virtual-hand grasping: Leap Motion hands in PyBullet, grasp rules "
        "validated against physics, manipulator shooting trials.",
    )
    from .. import __version__

    parser.add_argument("--version", action="version", version=f"vgrasp {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        if info.name.startswith("_") or info.name == "policy":
            continue
        module = importlib.import_module(f"{__name__}.{info.name}")
        register = getattr(module, "register", None)
        if register is not None:
            register(sub)
    return parser


def _error(prog: str, message) -> int:
    print(f"{prog}: error: {policy.one_line(message)}", file=sys.stderr)
    return policy.EXIT_INPUT


def _quiet_stdout() -> None:
    """After a closed pipe: point stdout at /dev/null so the interpreter's final flush stays silent."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):  # stdout is not a file descriptor (captured in-process)
        pass


def _prog(args) -> str:
    """The (sub)command's name for its messages: ``vgrasp rules check``, ``vgrasp render demo``. Only
    ``render`` names a sub-command by ``source``: other commands' ``source`` is a file (``record --from``)."""
    keys = ("command", "rules_command") + (("source",) if getattr(args, "command", None) == "render" else ())
    return "vgrasp" + "".join(f" {v}" for k in keys if isinstance(v := getattr(args, k, None), str))


def _load_parser() -> policy.Parser:
    """:func:`build_parser`, which imports every command's module, with Ctrl-C noted instead of raised
    meanwhile: a library that catches ``BaseException`` around an optional import (trimesh does) would
    swallow the ``KeyboardInterrupt``. One that came is raised afterwards."""
    if threading.current_thread() is not threading.main_thread():
        return build_parser()
    came = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: came.append(signum))
    try:
        parser = build_parser()
    finally:
        signal.signal(signal.SIGINT, previous)
    if came:
        raise KeyboardInterrupt
    return parser


def main(argv: list[str] | None = None) -> int:
    try:
        parser = _load_parser()
    except KeyboardInterrupt:
        print("vgrasp: interrupted", file=sys.stderr)
        return policy.EXIT_INTERRUPTED
    try:
        args, extra = parser.parse_known_args(argv)
    except policy.UsageError as exc:
        return _error(exc.prog, exc)
    prog = _prog(args)
    if extra:  # named by the (sub)command they were given to, not by the top level
        return _error(prog, f"unrecognized arguments: {' '.join(extra)} (see {prog} --help)")
    if not getattr(args, "func", None):
        parser.print_help()
        return policy.EXIT_INPUT
    try:
        code = int(args.func(args) or 0)
        sys.stdout.flush()
        return code
    except BrokenPipeError:  # `vgrasp ... | head`: the reader has what it wanted
        policy.finish_outputs(interrupted=False)
        _quiet_stdout()
        return policy.EXIT_PIPE
    except InputError as exc:
        policy.finish_outputs(interrupted=False)
        return _error(prog, exc)
    except OSError as exc:  # an output folder or file that cannot be written, a full disk, ...
        policy.finish_outputs(interrupted=False)
        where = f"{exc.filename}: " if exc.filename else ""
        return _error(prog, f"{where}{exc.strerror or exc}")
    except RuntimeError as exc:
        from ..runner import TaskError

        if not isinstance(exc, TaskError):
            raise
        policy.finish_outputs(interrupted=False)
        print(f"{prog}: error: {policy.one_line(exc)} (the worker's traceback is stored with the run's failures)",
              file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        left = policy.finish_outputs(interrupted=True)
        print(f"{prog}: interrupted" + (f"; {'; '.join(left)}" if left else ""), file=sys.stderr)
        return policy.EXIT_INTERRUPTED
    finally:
        policy.finish_outputs(interrupted=False)  # a command that returned without committing


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
