"""Starting the browser view for a command with ``--view`` (policy.add_view's flags)."""
from __future__ import annotations

import math
import sys
import time
from contextlib import contextmanager

#: How often (s) a lingering view checks for its end (sleeps in these steps, so Ctrl-C is seen at once).
LINGER_STEP_S = 0.25


@contextmanager
def served(args, *, pace: bool, keep: bool = False):
    """``(feed, server)`` while the block runs: ``(None, None)`` without ``--view`` (and without ``keep``:
    an export alone needs a feed that keeps frames but no server). Prints ``view: URL`` on stderr first."""
    if not args.view and not keep:
        yield None, None
        return
    from ..view.feed import ViewFeed

    feed = ViewFeed(keep=keep, pace=pace and args.view)
    if not args.view:
        yield feed, None
        return
    from ..view.server import ViewServer

    server = ViewServer(feed, args.host, args.port, tls_cert=args.tls_cert, tls_key=args.tls_key)
    print(f"view: {server.url}", file=sys.stderr, flush=True)
    try:
        yield feed, server
    finally:
        server.close()


def linger_seconds(args, *, stopped_by_user: bool = False, interactive: bool | None = None) -> float:
    """How long the view keeps serving after the run: ``--linger S`` when given; else, when stdin and
    stderr are a terminal (a person who can press Ctrl-C and has the ``view:`` line in front of them)
    and the run was not ended by a Ctrl-C already, until Ctrl-C (inf); else 0 (pipes, tests, scripts:
    never hangs). ``interactive`` overrides the terminal check."""
    if args.linger is not None:
        return float(args.linger)
    if interactive is None:
        interactive = sys.stdin.isatty() and sys.stderr.isatty()
    return math.inf if interactive and not stopped_by_user else 0.0


def linger(args, server, *, stopped_by_user: bool = False) -> None:
    """After the run (its report printed): keep ``server`` serving the end state for :func:`linger_seconds`;
    Ctrl-C ends the wait (a normal end: the report is out)."""
    if server is None:
        return
    s = linger_seconds(args, stopped_by_user=stopped_by_user)
    if s <= 0:
        return
    until = "until Ctrl-C" if math.isinf(s) else f"for {s:g} s (Ctrl-C ends)"
    print(f"view: the run has ended; still serving its last frame at {server.url} {until}", file=sys.stderr, flush=True)
    end = time.monotonic() + s
    try:
        while (left := end - time.monotonic()) > 0:
            time.sleep(min(LINGER_STEP_S, left))
    except KeyboardInterrupt:
        pass
