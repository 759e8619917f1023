"""vgrasp — physics-based virtual-hand grasping for VR (Leap Motion hands in PyBullet)."""
import sys as _sys

from ._quiet import silenced as _silenced

__version__ = "0.1.0"

# Import pybullet once with C-level stderr silenced: its import prints a 'pybullet build time'
# banner there, which would make every one-line CLI error two lines.
if "pybullet" not in _sys.modules:
    with _silenced("stderr"):
        import pybullet  # noqa: F401
