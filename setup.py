"""Build of the optional compiled fast path ``vgrasp._accel`` (everything else is in pyproject.toml).

``optional=True``: on a machine without a C compiler the install still succeeds and vgrasp runs on
its pure-Python reference code (``vgrasp.accel.ENABLED`` is then False; ``vgrasp bench`` reports it).
``-ffp-contract=off`` keeps the C arithmetic operation for operation equal to the Python reference
(no fused multiply-adds).
"""
from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "vgrasp._accel",
            ["vgrasp/_accel.c"],
            extra_compile_args=["-O2", "-ffp-contract=off"],
            optional=True,
        )
    ]
)
