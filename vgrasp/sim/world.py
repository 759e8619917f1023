"""The simulation world: the one owner of a PyBullet client.

Everything that touches physics receives a :class:`Sim` (or its ``client``); there is no global
client id and no module-level ``pybullet`` call outside this package.
"""
from __future__ import annotations

from contextlib import contextmanager

from dataclasses import dataclass

import pybullet
import pybullet_data
from pybullet_utils.bullet_client import BulletClient

from .._quiet import silenced
from ..configio import Config, flag, integer, number
from ..observe import Observer, Tick
from ..units import GRAVITY


@dataclass(frozen=True)
class SimConfig(Config):
    """Physics settings.

    timestep_s
        One physics step. 1/240 s is PyBullet's default and what its contact model is tuned for.
    solver_iterations
        Constraint solver iterations per step. 50 is PyBullet's default; fewer make the palm
        constraint and finger motors softer (docs/pybullet.md: 131 µs/step at 10 vs ~300 µs at 50).
    gravity
        m/s² along −z.
    constraint_erp
        Error reduction per step of non-contact constraints (the palm coupling, joint limits).
        PyBullet ignores the per-constraint ``erp`` of ``changeConstraint`` for multibodies and uses
        this global one (measured: a 1 cm palm target step closes 20 %/step at its default 0.2,
        80 % at 0.8). 0.8 follows tracked motion within a step yet stays stable.
    contact_erp, friction_erp
        PyBullet's contact and friction error reduction, kept at 0.2 explicitly so that changing
        ``constraint_erp`` never changes contact behaviour.
    hands_collide
        Whether the two physics hands collide with each other (each always collides with the objects and
        the table). Default False, as Ultraleap's Physical Hands ship (``InterHandCollisions`` off): tracked
        hands that touch are pushed apart by the solver and stop following the tracking (docs/sessions.md
        "Two hands that touch": a clap's tracking error p95 rises from ~2 mm to tens of mm with it on).
    """

    what = "sim"

    timestep_s: float = number(1.0 / 240.0, gt=0, le=0.05, unit="s")
    solver_iterations: int = integer(50, ge=1, le=1000)
    gravity: float = number(GRAVITY, unit="m/s²")
    constraint_erp: float = number(0.8, gt=0, le=1)
    contact_erp: float = number(0.2, gt=0, le=1)
    friction_erp: float = number(0.2, gt=0, le=1)
    hands_collide: bool = flag(False)


class Sim:
    """A headless (DIRECT) or GUI PyBullet world.

    Use as a context manager, or call :meth:`close`; a closed Sim cannot be used again.
    """

    def __init__(self, config: SimConfig | None = None, *, gui: bool = False):
        self.config = config or SimConfig()
        mode = pybullet.GUI if gui else pybullet.DIRECT
        with silenced("stdout"):  # PyBullet's C code prints "argv[0]=" on connect: keep --json clean
            self.client = BulletClient(connection_mode=mode)
        # bound once: BulletClient.__getattr__ builds a new functools.partial on every access
        self._step_simulation = self.client.stepSimulation
        self._closed = False
        self._observers: list[Observer] = []
        self.reset()

    # -- lifecycle -------------------------------------------------------------------------
    def reset(self) -> None:
        """Empty the world and re-apply the physics settings."""
        c = self.client
        c.resetSimulation()
        c.setAdditionalSearchPath(pybullet_data.getDataPath())
        c.setGravity(0, 0, -self.config.gravity)
        c.setPhysicsEngineParameter(
            fixedTimeStep=self.config.timestep_s,
            numSolverIterations=self.config.solver_iterations,
            deterministicOverlappingPairs=1,
            erp=self.config.constraint_erp,
            contactERP=self.config.contact_erp,
            frictionERP=self.config.friction_erp,
        )
        self.time_s = 0.0
        self.steps = 0

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            try:
                self.client.disconnect()
            except pybullet.error:  # already gone
                pass

    def __enter__(self) -> "Sim":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self):  # pragma: no cover - best effort
        try:
            self.close()
        except Exception:
            pass

    # -- stepping ------------------------------------------------------------------------------
    def step(self, n: int = 1) -> None:
        """Advance ``n`` physics steps of ``config.timestep_s`` (each then seen by the observers)."""
        step = self._step_simulation
        dt = self.config.timestep_s
        if not self._observers:
            for _ in range(n):
                step()
            self.steps += n
            self.time_s += n * dt
            return
        for _ in range(n):
            step()
            self.steps += 1
            self.time_s += dt
            tick = Tick(self.steps, None, "step", self.time_s)
            for observer in tuple(self._observers):
                observer(tick)

    @property
    def observed(self) -> bool:
        """Whether an observer is watching the steps (:meth:`observe`)."""
        return bool(self._observers)

    @contextmanager
    def observe(self, observer: Observer):
        """While active, ``observer`` sees a ``Tick(kind="step")`` after every :meth:`step` (the one way
        to watch physics steps: never replace the client's ``stepSimulation``)."""
        self._observers.append(observer)
        try:
            yield self
        finally:
            self._observers.remove(observer)

    # -- scene helpers ---------------------------------------------------------------------------
    def add_ground(self) -> int:
        """A static plane at z = 0."""
        return self.client.loadURDF("plane.urdf", useFixedBase=True)

    def add_box(self, half_extents, position, *, mass: float = 0.0, rgba=(0.6, 0.6, 0.6, 1.0),
                friction: float = 1.0) -> int:
        """A box; ``mass = 0`` makes it static. Returns the body id."""
        c = self.client
        col = c.createCollisionShape(pybullet.GEOM_BOX, halfExtents=list(half_extents))
        vis = c.createVisualShape(pybullet.GEOM_BOX, halfExtents=list(half_extents), rgbaColor=list(rgba))
        body = c.createMultiBody(mass, col, vis, basePosition=list(position))
        c.changeDynamics(body, -1, lateralFriction=friction)
        return body
