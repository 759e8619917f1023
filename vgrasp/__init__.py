"""vgrasp — physics-based virtual-hand grasping for VR (Leap Motion hands in PyBullet)."""
import os as _os
import sys as _sys

__version__ = "0.1.0"


def _import_pybullet_quietly() -> None:
    """Import pybullet once with C-level stderr silenced: its import prints a 'pybullet build time'
    banner there, which would make every one-line CLI error two lines."""
    if "pybullet" in _sys.modules:
        return
    try:
        fd = _sys.__stderr__.fileno()
    except (AttributeError, OSError, ValueError):
        import pybullet  # noqa: F401
        return
    _sys.__stderr__.flush()
    saved = _os.dup(fd)
    try:
        devnull = _os.open(_os.devnull, _os.O_WRONLY)
        _os.dup2(devnull, fd)
        _os.close(devnull)
        import pybullet  # noqa: F401
    finally:
        _os.dup2(saved, fd)
        _os.close(saved)


_import_pybullet_quietly()
