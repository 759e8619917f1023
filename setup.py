"""Build of the optional compiled fast path ``vgrasp._accel`` (everything else is in pyproject.toml).

``optional=True``: on a machine without a C compiler the install still succeeds and vgrasp runs on
its pure-Python reference code (``vgrasp.accel.ENABLED`` is then False; ``vgrasp bench`` reports it).
``-ffp-contract=off`` keeps the C arithmetic operation for operation equal to the Python reference
(no fused multiply-adds). The source's hash is compiled in, so that :mod:`vgrasp.accel` can refuse
a build older than ``vgrasp/_accel.c`` (an editable install whose C source changed since).
"""
import hashlib
from pathlib import Path

from setuptools import Extension, setup

SOURCE = "vgrasp/_accel.c"
SOURCE_HASH = hashlib.sha256((Path(__file__).parent / SOURCE).read_bytes()).hexdigest()[:16]

setup(
    ext_modules=[
        Extension(
            "vgrasp._accel",
            [SOURCE],
            extra_compile_args=["-O2", "-ffp-contract=off"],
            define_macros=[("VGRASP_ACCEL_SOURCE_HASH", f'"{SOURCE_HASH}"')],
            optional=True,
        )
    ]
)
