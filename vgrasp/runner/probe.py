"""Small real tasks for checking an executor or a cluster: the runner's tests and benchmark use them.

They live in the package (not in the tests) because Dask and spawned pool workers must import a
task's function by module path. Results are plain JSON and deterministic given the arguments, so
any executor must give byte-identical stored results.

- :func:`noop` — returns its argument (measures per-task overhead).
- :func:`seeded_work` — a seeded numpy computation (no BLAS, so bit-identical across processes).
- :func:`logged_work` — :func:`seeded_work` that first appends ``"PID KEY"`` to a side file, so a
  test can count how often each task really ran (e.g. across ``kill -9`` and resume).
- :func:`sim_worker_init` / :func:`sim_drop` — the per-worker PyBullet client pattern: each worker
  opens one DIRECT :class:`~vgrasp.sim.Sim` once and reuses it for every task.
"""
from __future__ import annotations

import os
import time

import numpy as np

from .executors import worker_resource

#: Draws per :func:`seeded_work` call by default: ~0.1 ms of numpy, a "trivial" task.
SEEDED_WORK_DRAWS = 256
#: :func:`sim_drop`: box half extent (m), drop height (m), seconds simulated. A 2 cm cube dropped
#: from 10–20 cm settles on the ground within 0.5 s at 240 Hz.
DROP_HALF_EXTENT_M = 0.02
DROP_HEIGHTS_M = (0.10, 0.20)
DROP_DURATION_S = 0.5
#: :func:`sim_drop` box mass, kg.
DROP_MASS_KG = 0.1

#: How many Sims this process opened through :func:`sim_worker_init` / :func:`sim_drop`.
_SIMS_OPENED = 0


def noop(x=None):
    """Return ``x`` unchanged."""
    return x


def seeded_work(seed: int, n: int = SEEDED_WORK_DRAWS) -> dict:
    """A deterministic numpy computation on ``n`` seeded normal draws.

    Returns
    -------
    dict with ``seed``, ``n``, ``sum_sq`` (Σx²), ``median`` and ``first`` (x[0]); floats are exact
    (no multithreaded reductions), so results are bit-identical in any process.
    """
    if not isinstance(seed, int) or seed < 0:
        raise ValueError(f"seed must be an int ≥ 0, got {seed!r}")
    if not isinstance(n, int) or n < 1:
        raise ValueError(f"n must be an int ≥ 1, got {n!r}")
    x = np.random.default_rng(seed).standard_normal(n)
    return {"seed": seed, "n": n, "sum_sq": float(np.sum(x * x)),
            "median": float(np.median(x)), "first": float(x[0])}


def logged_work(log_path: str, key: str, seed: int, n: int = SEEDED_WORK_DRAWS,
                sleep_s: float = 0.0) -> dict:
    """Append ``"PID KEY\\n"`` to ``log_path`` (one ``O_APPEND`` write), sleep, then :func:`seeded_work`."""
    fd = os.open(log_path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        os.write(fd, f"{os.getpid()} {key}\n".encode())
    finally:
        os.close(fd)
    if sleep_s > 0:
        time.sleep(sleep_s)
    return seeded_work(seed, n)


def failing(message: str = "probe failure"):
    """Always raises ``ValueError(message)`` (for testing failure handling)."""
    raise ValueError(message)


def exit_worker(code: int = 1):
    """End the calling process at once (``os._exit``): simulates a worker that dies mid-task.

    Only for pool or Dask workers; in-process it would end the caller.
    """
    os._exit(code)


def _open_sim():
    global _SIMS_OPENED
    from ..sim import Sim

    _SIMS_OPENED += 1
    return Sim()


def sim_worker_init() -> None:
    """Worker initializer: open this worker's DIRECT Sim once (eagerly)."""
    worker_resource("sim", _open_sim)


def drop_box(sim, seed: int) -> dict:
    """In ``sim`` (reset first): drop a cube from a seeded height onto the ground; its resting pose.

    Returns
    -------
    dict with ``seed``, ``height_m`` (drop height), ``z_m`` (final centre height, ≈ half extent),
    ``steps``.
    """
    sim.reset()
    sim.add_ground()
    height = float(np.random.default_rng(seed).uniform(*DROP_HEIGHTS_M))
    half = DROP_HALF_EXTENT_M
    body = sim.add_box((half, half, half), (0.0, 0.0, height), mass=DROP_MASS_KG)
    steps = int(round(DROP_DURATION_S / sim.config.timestep_s))
    sim.step(steps)
    pos, _ = sim.client.getBasePositionAndOrientation(body)
    return {"seed": seed, "height_m": height, "z_m": float(pos[2]), "steps": steps}


def sim_drop(seed: int) -> dict:
    """:func:`drop_box` in this worker's own Sim, plus who ran it.

    Returns the :func:`drop_box` dict under ``"physics"`` (deterministic) and, under ``"worker"``,
    ``pid``, ``sims_opened`` (Sims this process opened: 1 when the client is reused) and
    ``client_id`` (the PyBullet physics client id).
    """
    sim = worker_resource("sim", _open_sim)
    physics = drop_box(sim, seed)
    return {"physics": physics,
            "worker": {"pid": os.getpid(), "sims_opened": _SIMS_OPENED,
                       "client_id": int(sim.client._client)}}
