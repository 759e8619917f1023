"""The object cache: one directory per content hash, published atomically.

Layout: ``<root>/<key>/`` holds ``object.urdf``, ``visual.obj``, ``collision.obj``, ``mesh.npz`` and
``meta.json``. An entry is built in ``<root>/.tmp-<key>-XXXX/`` and published with one
``os.rename`` — a directory appears complete or not at all, so a run killed mid-build leaves only a
``.tmp-*`` directory, which is never read and is removed once it is older than
:data:`STALE_TMP_S`. Two processes building the same entry race harmlessly: the first rename
wins and the loser discards its copy.
"""
from __future__ import annotations

import json
import os
import shutil
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

#: Environment variable naming the vgrasp cache root; objects live in ``$VGRASP_CACHE/objects``.
CACHE_ENV = "VGRASP_CACHE"
#: Default object cache (XDG convention).
DEFAULT_CACHE = Path("~/.cache/vgrasp/objects")
#: Temporary build directories older than this (s) belong to dead runs and are deleted.
STALE_TMP_S = 3600.0
META_FILE = "meta.json"


def cache_root(cache_dir=None) -> Path:
    """The object cache directory: ``cache_dir`` if given, else ``$VGRASP_CACHE/objects``, else
    ``~/.cache/vgrasp/objects``. Created if missing."""
    if cache_dir is not None:
        root = Path(cache_dir)
    elif os.environ.get(CACHE_ENV):
        root = Path(os.environ[CACHE_ENV]) / "objects"
    else:
        root = DEFAULT_CACHE
    root = root.expanduser()
    root.mkdir(parents=True, exist_ok=True)
    return root


def read_entry(root: Path, key: str) -> dict | None:
    """The ``meta.json`` of a published entry, or ``None`` when there is none (or it is unreadable)."""
    meta = root / key / META_FILE
    try:
        return json.loads(meta.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def _remove_stale(root: Path) -> None:
    now = time.time()
    for p in root.glob(".tmp-*"):
        try:
            if now - p.stat().st_mtime > STALE_TMP_S:
                shutil.rmtree(p, ignore_errors=True)
        except OSError:
            pass


@contextmanager
def building(root: Path, key: str) -> Iterator[Path]:
    """Yield a fresh scratch directory; on normal exit publish it as ``root/key``.

    The body must write ``meta.json`` last-or-anywhere; publication is the rename. If the entry
    already exists when publishing (another process won), the scratch copy is discarded. On an
    exception the scratch directory is removed and nothing is published.
    """
    _remove_stale(root)
    tmp = Path(tempfile.mkdtemp(prefix=f".tmp-{key}-", dir=root))
    try:
        yield tmp
        final = root / key
        if final.exists() and read_entry(root, key) is None:
            shutil.rmtree(final, ignore_errors=True)  # a damaged entry (edited by hand): replace it
        try:
            os.rename(tmp, final)
        except OSError:
            if read_entry(root, key) is None:
                raise
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)


def write_json(path: Path, data: dict) -> None:
    path.write_text(json.dumps(data, indent=1, sort_keys=True), encoding="utf-8")
