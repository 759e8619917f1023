"""The optional compiled fast path of the per-frame work, and the switch that turns it off.

``vgrasp._accel`` (C, ``vgrasp/_accel.c``, built by ``pip install``) does two per-frame jobs whose
pure-Python versions remain the reference definitions, tested against it frame by frame
(``tests/test_accel.py``):

* parsing and validating a clean protocol-v6 frame (:func:`vgrasp.leap.protocol.parse_v6_frame`);
  it refers anything not plainly valid to the Python parser, which names the problem;
* the analytic retargeting of one hand (:meth:`vgrasp.hand.model.HandModel.retarget`).

Set ``VGRASP_PURE=1`` in the environment to run the reference code only (e.g. to compare);
:func:`enabled` then says False, as it does when the extension was not built, and :data:`reason` why.
"""
from __future__ import annotations

import hashlib
import os
from pathlib import Path

#: The environment variable that turns the compiled fast path off ("1", "true", "yes").
PURE_ENV = "VGRASP_PURE"

#: Values within this distance of a validation threshold (a unit vector's length tolerance, the
#: palm normal/direction parallel limit) are referred to the Python reference, so that rounding
#: differences between the two can never decide a frame's fate.
BORDER = 1e-9


#: Why the fast path is not in use ("" when it is): set by :func:`module`.
reason = ""


def _load():
    global reason
    if os.environ.get(PURE_ENV, "").strip().lower() in ("1", "true", "yes"):
        reason = f"{PURE_ENV} is set"
        return None
    try:
        from . import _accel
    except ImportError as exc:
        reason = f"vgrasp._accel was not built ({exc})"
        return None
    source = Path(__file__).with_name("_accel.c")  # present in a source checkout / editable install
    if source.is_file():
        digest = hashlib.sha256(source.read_bytes()).hexdigest()[:16]
        if digest != getattr(_accel, "SOURCE_HASH", ""):
            reason = "vgrasp._accel is older than vgrasp/_accel.c: rebuild it with pip install -e ."
            return None
    from .hand.model import DIRECT_MIN_COS, HINGE_EPS, HINGE_MIN_SIN
    from .leap.frame import PARALLEL_MAX, UNIT_TOLERANCE, ZERO_VECTOR
    from .leap.protocol import _INT_LIMIT
    from .units import LEAP2WORLD_AXES, LEAP2WORLD_SIGN, MM, US

    _accel.configure(list(LEAP2WORLD_AXES), [float(v) for v in LEAP2WORLD_SIGN], MM, US, UNIT_TOLERANCE,
                     ZERO_VECTOR, PARALLEL_MAX, _INT_LIMIT, BORDER, HINGE_MIN_SIN, DIRECT_MIN_COS, HINGE_EPS)
    return _accel


_module = None
_loaded = False


def module():
    """The configured ``vgrasp._accel`` module, or ``None`` (not built, or ``VGRASP_PURE`` set)."""
    global _module, _loaded
    if not _loaded:
        _module = _load()
        _loaded = True
    return _module


def enabled() -> bool:
    """Whether the compiled fast path is in use in this process."""
    return module() is not None
