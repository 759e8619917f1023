"""The virtual shooting trial (seed 001 §7): a manipulator holds a gun and shoots at the 10-ring target.

Two worlds, as in the seed's teleoperation set-up: the **hand side** (the operator's virtual hand, the
virtual gun it grasps, the grasp engine) and the **arm side** (the Baxter left arm holding the gun at its
flange, the target paper). Both are :class:`~vgrasp.sim.Sim` s of their own.

One operation (``operation index`` n of a subject in a mode), simulated time from the start signal:

* **gesture** — the operator (:class:`~vgrasp.operators.human.GestureOperator`) reaches over the virtual
  gun (upside down in a cradle, grip butt up), comes down on it from above and closes the power grasp;
  the frames go through the :class:`~vgrasp.tracking.HandTracker` and the
  :class:`~vgrasp.engine.GraspEngine`, which must validate the grasp (attach). At attach the gun's pose
  relative to the palm (``palm2gun``, measured in physics) carries over to the arm and the hand world
  stops (it is only needed for the grasp: aiming moves the arm's gun, not the virtual one — a held gun
  is never released in this task; one hand world serves the trial, reset to its settled state at each
  operation's start, and its physics only steps once the hand is near the gun, see :class:`HandScene`;
  the arm world waits until the attach, when mounting resets it): the arm's gun is fixed at the flange with
  ``flange2gun = palm2gun``, the arm is placed so the barrel points at the start aim point, and the
  :class:`~vgrasp.arm.mapping.CartesianMapper` engages (incremental control, eq 11 axes, scale k, the
  clutch). From then on each frame's palm maps to a flange target, which the arm follows (IK, position
  motors) after the gesture latency. The trigger is the index curl, recognised in each frame's joint
  angles (:class:`TriggerDetector`).
* **handle** — :class:`~vgrasp.operators.handle.HandleOperator` drives a
  :class:`~vgrasp.operators.handle.Gamepad` (rate control, dead band, speed levels, latency); the gun is
  fixed at the flange with the nominal grip transform; the fire button shoots.

A shot is a ray from the arm's gun muzzle along its barrel (:func:`vgrasp.tasks.target.shoot`, PyBullet
``rayTest``) scored by ring; the time is the simulated time from the start signal to the shot.
"""
from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

import numpy as np

from ..arm.dh import BAXTER_LEFT, IKConfig, jacobian_from_frames, rotation_error
from ..arm.mapping import CartesianMapper, MappingConfig
from ..arm.pose import invert, pose_matrix
from ..configio import load
from ..operators.handle import Gamepad, GamepadConfig, HandleOperator
from ..operators.human import GestureOperator, GestureScene, TrackingNoise
from ..operators.scripted import TOP_GRASP_PALM2WORLD
from ..operators.subject import Population, subject_seed
from ..sim.world import Sim, SimConfig
from ..units import quat_to_mat
from .target import Target, add_target_board, shoot

MODES = ("gesture", "handle")
MODE_CODES = {"gesture": 1, "handle": 2}
GRASPS = ("engine", "none")

# --- geometry and numerics: judgement calls ------------------------------------------------------------
#: The designed grasp of the gun, in the palm frame (palm axes: x = y × z, y = normal out of the palm, z =
#: toward the fingers). The hand-side gun stands **upside down** (slide down in a cradle, grip butt up)
#: under a palm-down hand, and the hand closes the scripted power grasp on the top of the grip — the grasp
#: the engine demonstrably attaches on a standing cylinder (tests/test_engine.py), not a sideways pistol
#: grip (whose approach knocked the gun off its rack). Gun axes in the palm frame: barrel (object x) =
#: palm z (toward the fingers), object y = palm x, up the gun (object z) = palm y (out of the palm), so the
#: butt faces the palm. Columns: object x, y, z in palm axes.
PALM2OBJ_R = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
#: Where the power grasp encloses (palm frame, m): the centre of the space the fingers and thumb close
#: round (tests/test_engine.py ``GRASP_CENTRE_PALM``); the grip centre goes there in palm x and z.
GRASP_CENTRE_PALM = (0.0, 0.040, 0.028)
#: Gap between the palm surface (its half thickness, 12 mm, from the palm centre) and the butt (m): the
#: engine test's TOP_GAP.
PALM_HALF_THICKNESS_M = 0.012
BUTT_GAP_M = 0.003
#: Gun orientation on the arm side: barrel (object x) along base −x, the grip's up (object z) along +z.
#: With eq 11 the hand moving away from the user (world +y) moves the arm along base −x, so the target
#: lies along −x and hand right/up = aim right/up.
ARM_GUN_R = np.diag([-1.0, -1.0, 1.0])
#: Damped-least-squares damping and orientation weight of the per-frame IK tracking step (the same
#: values as :mod:`vgrasp.arm.dh`'s IK).
TRACK_DAMPING = 0.01
TRACK_ORIENTATION_WEIGHT = 0.3
#: IK iterations per control tick (the target moves ≤ a few mm per tick). Measured on a 10 cm, 1.5 s
#: minimum-jerk aim move: one iteration per tick keeps the aim point within 0.13 mm of the 240 Hz /
#: 50-iteration reference, the same as two (docs/shooting.md "Speed").
TRACK_ITERATIONS = 1
#: Palm pose at the grasp on the hand side (world m): palm down, fingers along +y (the scripted
#: :data:`~vgrasp.operators.scripted.TOP_GRASP_PALM2WORLD`), 25 cm above the hand world's floor.
HAND_GRASP_POSITION = (0.0, 0.10, 0.25)
#: Rest pose of the hand: 16 cm right of and 15 cm nearer than the grasp pose, same height, same
#: orientation (a right hand waiting beside the stand; the reach rises over the gun, then comes down).
HAND_REST_POSITION = (0.16, -0.05, 0.25)
HAND_REST_ROTATION = TOP_GRASP_PALM2WORLD
#: Pre-grasp rise (m): the reach ends this far above the grasp pose and the hand comes straight down
#: (the scripted reach's approach from above; 8 cm clears the grip's top with the open fingers).
APPROACH_M = 0.08
#: The cradle the upside-down gun rests in (static boxes): a base under the slide and two side rails
#: RAIL_HEIGHT_M high, RAIL_WIDTH_M wide, CRADLE_CLEARANCE_M beside the slide (they keep it upright; the
#: grip, 88 mm above the slide's bottom, is far from them). The slide is the part above SLIDE_Z_M in the
#: object frame. RACK_SETTLE_STEPS (0.1 s) let the gun settle before the hand comes: measured, the gun then
#: drifts 6 µm over the next second (1 mm without settling, 0 after 60 steps).
SLIDE_Z_M = 0.088
RAIL_HEIGHT_M = 0.012
RAIL_WIDTH_M = 0.01
CRADLE_CLEARANCE_M = 0.001
RACK_SETTLE_STEPS = 24
#: IK for placing the arm at an operation's start pose: many seeded restarts (a cold solve, once per
#: operation; the default 8 restarts missed some start poses of the Baxter arm with the gun).
MOUNT_IK = IKConfig(restarts=48)
#: Trigger recogniser thresholds on the index flexion sum (rad): grip posture 60°, pulled 155°.
TRIGGER_FIRE_RAD = math.radians(120.0)
TRIGGER_REARM_RAD = math.radians(95.0)
#: Near-gun rule of the hand world (m): physics starts stepping in the first frame in which the hand body's
#: collision shapes come this close to the gun or its cradle; before, the hand cannot touch anything and its
#: body is teleported along the tracked path instead. 3 cm is over three frames of the fastest reach (peak
#: ~1 m/s, 9 mm per 110 Hz frame) and six of the final approach (peak ~0.5 m/s), so the hand always arrives
#: through physics, its lag behind the tracked pose settled (statistics against stepping throughout:
#: docs/shooting.md "Speed").
NEAR_GUN_M = 0.03


def _vec(name, v, n=3):
    a = tuple(float(x) for x in v)
    if len(a) != n or not all(math.isfinite(x) for x in a):
        raise ValueError(f"{name} must be {n} finite numbers, got {list(v)!r}")
    return a


@dataclass(frozen=True)
class ShootingConfig:
    """The trial protocol and scene (TOML: top-level keys, plus ``[mapping]``, ``[gamepad]``,
    ``[population]``, ``[tracking_noise]`` tables).

    subjects, shots, modes, seed : seed 001 §7: 15 subjects, 10 operations per mode, both modes.
    target_distance_m : muzzle (home) to target plane. Seed 001 gives none; 1.0 m (judgement).
    start_offset_min_m, start_offset_max_m : distance of the start aim point from the target centre
        (uniform, uniform direction); the operator must bring the aim over. Judgement: 6–15 cm.
    home_muzzle : the home muzzle position in the arm base frame (m): reachable by the Baxter arm with
        the gun pointing along −x (measured: IK succeeds at the home aim and ±15 cm around it).
    rate_hz : tracking / control rate (a Leap's 110 Hz).
    visual_delay_s : stereo camera → HMD display latency before the subject sees the scene (judgement,
        0.1 s for a video see-through HMD).
    hmd_pixel_rad : angular size of one HMD pixel (Oculus CV1: 1080 × 1200 per eye over ~94° → ~1.5 mrad).
    viewing_distance_m : camera to target (m).
    localisation_sd_px : SD of one look's estimate of where the aim point lies, in HMD pixels — the
        perception floor is this many pixels at the viewing distance. Position (vernier) judgements are
        hyperacute, finer than the receptor or pixel grid (Westheimer 1975); with anti-aliased rendering a
        sub-pixel floor is the judgement: 0.5 px.
    gesture_latency_s : hand → arm command latency of the gesture mode (Leap pipeline + mapping; judgement
        0.05 s; the handle's latency is ``gamepad.latency_s``).
    max_operation_s : an operation without a shot by then ends as a miss (ring 0).
    grasp : "engine" (the engine must validate the grasp — the protocol) or "none" (the operation starts
        with the gun at the flange in the nominal grip and the hand already aiming; for testing the aiming
        chain).
    arm_solver_iterations : PyBullet solver iterations of the arm world (the arm has no contacts; 240 Hz
        steps kept: stepping it at the 110 Hz control rate moved the aim point up to 2.7 mm from the
        240 Hz / 50-iteration reference on a 10 cm move, 20 iterations at 240 Hz 0.13 mm, 15 and 10
        iterations ~0.5 mm for only ~10 % less step time — measured, docs/shooting.md "Speed").
    hand_solver_iterations : solver iterations of the hand world (the grasp phase; PyBullet's 50).
    """

    subjects: int = 15
    shots: int = 10
    modes: tuple = MODES
    seed: int = 1
    target_distance_m: float = 1.0
    start_offset_min_m: float = 0.06
    start_offset_max_m: float = 0.15
    home_muzzle: tuple = (0.1, 0.2, 0.2)
    rate_hz: float = 110.0
    visual_delay_s: float = 0.1
    hmd_pixel_rad: float = 0.0015
    viewing_distance_m: float = 1.5
    localisation_sd_px: float = 0.5
    gesture_latency_s: float = 0.05
    max_operation_s: float = 60.0
    grasp: str = "engine"
    hand_side: str = "right"
    arm_solver_iterations: int = 20
    hand_solver_iterations: int = 50
    mapping: MappingConfig = field(default_factory=MappingConfig)
    gamepad: GamepadConfig = field(default_factory=GamepadConfig)
    population: Population = field(default_factory=Population)
    tracking_noise: TrackingNoise = field(default_factory=TrackingNoise)
    engine: dict = field(default_factory=lambda: {"pairing": "opposition"})

    def __post_init__(self):
        set_ = object.__setattr__
        for name in ("subjects", "shots", "seed", "arm_solver_iterations", "hand_solver_iterations"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < (0 if name == "seed" else 1):
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
        modes = tuple(self.modes)
        if not modes or any(m not in MODES for m in modes) or len(set(modes)) != len(modes):
            raise ValueError(f"modes must be a non-empty subset of {list(MODES)}, got {list(modes)}")
        set_(self, "modes", modes)
        for name in ("target_distance_m", "start_offset_max_m", "rate_hz", "viewing_distance_m",
                     "max_operation_s", "hmd_pixel_rad", "localisation_sd_px"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive number, got {v!r}")
        for name in ("start_offset_min_m", "visual_delay_s", "gesture_latency_s"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a number >= 0, got {v!r}")
        if self.start_offset_min_m > self.start_offset_max_m:
            raise ValueError(f"start_offset_min_m must not exceed start_offset_max_m, got "
                             f"{self.start_offset_min_m} > {self.start_offset_max_m}")
        set_(self, "home_muzzle", _vec("home_muzzle", self.home_muzzle))
        if self.grasp not in GRASPS:
            raise ValueError(f"grasp must be one of {list(GRASPS)}, got {self.grasp!r}")
        if self.hand_side not in ("right", "left"):
            raise ValueError(f"hand_side must be 'right' or 'left', got {self.hand_side!r}")
        for name, cls in (("mapping", MappingConfig), ("gamepad", GamepadConfig), ("population", Population),
                          ("tracking_noise", TrackingNoise)):
            v = getattr(self, name)
            if isinstance(v, dict):
                v = cls.from_dict(v) if hasattr(cls, "from_dict") else cls(**v)
                set_(self, name, v)
            if not isinstance(v, cls):
                raise ValueError(f"{name} must be a table of {cls.__name__} settings")
        if self.mapping.mode != "incremental":
            raise ValueError(f"the shooting task uses incremental mapping (seed 001 §5), got mode {self.mapping.mode!r}")
        if not isinstance(self.engine, dict):
            raise ValueError(f"engine must be a table of GraspConfig settings, got {self.engine!r:.60}")

    @classmethod
    def from_dict(cls, data: dict) -> "ShootingConfig":
        data = dict(data)
        trial = data.pop("trial", {})
        merged = {**trial, **data}
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(merged) - known)
        if unknown:
            raise ValueError(f"unknown shooting setting(s) {unknown}; known: {sorted(known)}")
        for k in ("modes", "home_muzzle"):
            if isinstance(merged.get(k), list):
                merged[k] = tuple(merged[k])
        return cls(**merged)

    @classmethod
    def from_toml(cls, path) -> "ShootingConfig":
        return load(path, cls.from_dict, what="shooting config")

    def to_dict(self) -> dict:
        d = {f.name: getattr(self, f.name) for f in fields(self)}
        for k in ("mapping", "gamepad", "tracking_noise"):
            d[k] = asdict(d[k])
        d["population"] = {f.name: asdict(getattr(self.population, f.name)) for f in fields(self.population)}
        d["modes"] = list(self.modes)
        d["home_muzzle"] = list(self.home_muzzle)
        return d

    @property
    def perception_floor_m(self) -> float:
        """SD floor of one look's perceived aim error: ``localisation_sd_px`` HMD pixels at the viewing
        distance (m)."""
        return self.localisation_sd_px * self.hmd_pixel_rad * self.viewing_distance_m


# --- the trigger recogniser -------------------------------------------------------------------------------
class TriggerDetector:
    """The trigger gesture from a frame's joint angles: the index finger's flexion sum (retargeted with the
    hand model) rising through ``fire_rad`` after having been below ``rearm_rad`` (hysteresis)."""

    def __init__(self, model, fire_rad: float = TRIGGER_FIRE_RAD, rearm_rad: float = TRIGGER_REARM_RAD, *,
                 model_for=None):
        """``model_for`` : optional callable ``HandFrame -> HandModel`` (e.g. the calibrated model of the
        frame's hand id, :mod:`vgrasp.tasks.shooting_input`); without it every frame uses ``model``."""
        if not rearm_rad < fire_rad:
            raise ValueError(f"rearm_rad must be below fire_rad, got {rearm_rad} >= {fire_rad}")
        self.model, self.fire_rad, self.rearm_rad = model, fire_rad, rearm_rad
        self.model_for = model_for
        self.armed = False

    def curl(self, hand) -> float:
        q = (self.model if self.model_for is None else self.model_for(hand)).retarget(hand)
        return float(q[1, 1] + q[1, 2] + q[1, 3])

    def update(self, hand) -> bool:
        c = self.curl(hand)
        if c <= self.rearm_rad:
            self.armed = True
            return False
        if self.armed and c >= self.fire_rad:
            self.armed = False
            return True
        return False


# --- the arm side ------------------------------------------------------------------------------------------
def nominal_palm2obj(tool) -> np.ndarray:
    """The gun's object frame in the palm frame for the designed grasp (4×4, m): :data:`PALM2OBJ_R`, the grip
    centre (``tool.grip_position``) at :data:`GRASP_CENTRE_PALM` in palm x and z, the butt (object z = 0)
    :data:`BUTT_GAP_M` beyond the palm surface."""
    g = PALM2OBJ_R @ np.asarray(tool.grip_position, dtype=float)
    T = np.eye(4)
    T[:3, :3] = PALM2OBJ_R
    T[:3, 3] = [GRASP_CENTRE_PALM[0] - g[0], PALM_HALF_THICKNESS_M + BUTT_GAP_M, GRASP_CENTRE_PALM[2] - g[2]]
    return T


def grasp_palm_pose() -> tuple[np.ndarray, np.ndarray]:
    """The hand side's grasp palm pose: (position (3,) m, palm2world (3, 3))."""
    return np.asarray(HAND_GRASP_POSITION, dtype=float), np.asarray(TOP_GRASP_PALM2WORLD, dtype=float)


class ArmScene:
    """The arm side: Baxter left arm (base at the world origin), the target, and the gun at the flange."""

    @staticmethod
    def tool_spec():
        """The gun's ``[tool]`` (muzzle, barrel axis, grip frame)."""
        from ..objects import resolve_object

        spec = resolve_object("gun")
        if spec.tool is None:
            raise ValueError("the gun spec has no [tool] (muzzle, barrel axis, grip frame)")
        return spec.tool

    def __init__(self, config: ShootingConfig, sim: Sim | None = None):
        from ..arm.body import ArmBody
        from ..objects import load_object, resolve_object

        self.config = config
        self.sim = sim or Sim(SimConfig(solver_iterations=config.arm_solver_iterations))
        self.arm = ArmBody(self.sim, BAXTER_LEFT)
        self.chain = BAXTER_LEFT
        spec = resolve_object("gun")
        if spec.tool is None:
            raise ValueError("the gun spec has no [tool] (muzzle, barrel axis, grip frame)")
        self.tool = spec.tool
        self.gun = load_object(self.sim, spec, position=(0.0, 0.0, -5.0))
        lp, lo = self.sim.client.getDynamicsInfo(self.gun.body_id, -1)[3:5]
        self._obj2com = pose_matrix(lp, lo)
        self.muzzle_obj = np.asarray(self.tool.muzzle)
        self.barrel_obj = np.asarray(self.tool.barrel_axis)
        com2obj = invert(self._obj2com)
        self._muzzle_com = com2obj[:3, :3] @ self.muzzle_obj + com2obj[:3, 3]
        self._barrel_com = com2obj[:3, :3] @ self.barrel_obj
        self._track_damping = TRACK_DAMPING ** 2 * np.eye(6)
        home = np.asarray(config.home_muzzle)
        centre = home - np.array([config.target_distance_m, 0.0, 0.0])
        self.target = Target(centre, normal=(1.0, 0.0, 0.0), up=(0.0, 0.0, 1.0))
        self.board = add_target_board(self.sim, self.target)
        self._constraint = None
        self.flange2obj = None
        self.q_cmd = None

    # -- setting up an operation ---------------------------------------------------------------------------
    def mount(self, flange2obj: np.ndarray, offset_uv) -> float:
        """Fix the gun at the flange with ``flange2obj`` and place the arm so the barrel points at the start
        aim point ``centre + offset_uv`` (perpendicular to the target). Returns the IK position error (m)."""
        c = self.sim.client
        if self._constraint is not None:
            c.removeConstraint(self._constraint)
        self.flange2obj = np.asarray(flange2obj, dtype=float)
        t = self.target
        aim = t.centre + offset_uv[0] * t.u + offset_uv[1] * t.v
        muzzle = aim + t.normal * self.config.target_distance_m
        G = np.eye(4)
        G[:3, :3] = ARM_GUN_R
        G[:3, 3] = muzzle - ARM_GUN_R @ self.muzzle_obj
        F = G @ invert(self.flange2obj)
        res = self.chain.ik(F, None, config=MOUNT_IK, rng=np.random.default_rng(0))
        self.q_cmd = res.q.copy()
        self.arm.reset(res.q)
        self._constraint = self.arm.attach(self.gun.body_id, self.flange2obj @ self._obj2com)
        # attach moves the gun but keeps its velocity: the operation starts with the gun at rest on the
        # flange whatever it did before (a gun that fell while the hand world grasped would yank the arm)
        c.resetBaseVelocity(self.gun.body_id, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
        return float(res.pos_error_m)

    # -- per tick -------------------------------------------------------------------------------------------
    def track(self, T_flange: np.ndarray) -> None:
        """Joint targets toward a flange pose (base = world frame) by damped least squares from the last
        command (the target moves little per tick). One pass of the chain's frames gives both the flange
        pose and the Jacobian (the same numbers as ``chain.fk`` and ``chain.jacobian``)."""
        q = self.q_cmd
        w = TRACK_ORIENTATION_WEIGHT
        lower, upper = self.chain.lower, self.chain.upper
        for _ in range(TRACK_ITERATIONS):
            frames = self.chain.frames(q)
            F = frames[-1]
            J = jacobian_from_frames(frames)
            e = np.concatenate([T_flange[:3, 3] - F[:3, 3], w * rotation_error(T_flange[:3, :3], F[:3, :3])])
            J[3:] *= w
            q = np.clip(q + J.T @ np.linalg.solve(J @ J.T + self._track_damping, e), lower, upper)
        self.q_cmd = q
        self.arm.set_joint_targets(q)

    def gun_pose(self) -> np.ndarray:
        pos, quat = self.gun.pose()
        return pose_matrix(pos, quat)

    def flange2obj_measured(self) -> np.ndarray:
        """The gun's object frame in the flange frame as the physics has it now (4×4): FK of the arm's
        measured joint angles against the gun body's pose."""
        return invert(self.chain.fk(self.arm.joint_angles())) @ self.gun_pose()

    def muzzle_ray(self) -> tuple[np.ndarray, np.ndarray]:
        """The gun's muzzle (3,) m and barrel direction (3,) in the world, from the body's centre-of-mass
        pose (the muzzle and barrel precomputed in the COM frame: no per-call pose conversions)."""
        p, q = self.sim.client.getBasePositionAndOrientation(self.gun.body_id)
        R = quat_to_mat(q)
        return R @ self._muzzle_com + p, R @ self._barrel_com

    def aim_error(self) -> np.ndarray:
        """Where the barrel line meets the target plane, in target (u, v) coordinates (m)."""
        p, d = self.muzzle_ray()
        t = self.target
        den = float(d @ t.normal)
        if abs(den) < 1e-9:
            return np.array([np.inf, np.inf])
        s = float((t.centre - p) @ t.normal) / den
        h = p + s * d - t.centre
        return np.array([float(h @ t.u), float(h @ t.v)])

    def fire(self):
        p, d = self.muzzle_ray()
        return shoot(self.sim, p, d, 3.0 * self.config.target_distance_m + 1.0, target=self.target,
                     board_id=self.board, ignore=(self.gun.body_id, self.arm.body_id))

    def close(self) -> None:
        self.sim.close()


class _Delay:
    """A transport delay for (flange target, fire) commands."""

    def __init__(self, latency: float):
        self.latency = latency
        self.q: deque = deque()
        self.current = None

    def push(self, t, T, fire):
        self.q.append((t, T, fire))

    def pop(self, t):
        fire = False
        while self.q and self.q[0][0] <= t - self.latency + 1e-12:
            _, T, f = self.q.popleft()
            fire = fire or f
            if T is not None:
                self.current = T
        return self.current, fire


class _Seen:
    """What the subject sees: the aim error ``visual_delay_s`` ago."""

    def __init__(self, delay: float):
        self.delay = delay
        self.q: deque = deque()
        self.value = None

    def push(self, t, e):
        self.q.append((t, e))

    def at(self, t):
        while self.q and self.q[0][0] <= t - self.delay + 1e-12:
            self.value = self.q.popleft()[1]
        return self.value


# --- the hand side (gesture mode with the grasp engine) ------------------------------------------------------
class HandScene:
    """The operator's virtual hand, the virtual gun upside down in its cradle, the tracker and the engine.

    The gun stands where the designed grasp (:func:`nominal_palm2obj`) puts it under the grasp palm pose
    (:func:`grasp_palm_pose`); whether the hand really holds it is the engine's decision.

    One hand world serves all operations of a trial: :meth:`reset` removes the operation's hand body and
    constraints and restores the world saved after the gun settled in its cradle (PyBullet
    ``saveState`` / ``restoreState``), then starts a fresh tracker and engine — every operation begins
    from the same physics state.

    **Kinematic until near** (:data:`NEAR_GUN_M`): while the hand is far from the gun it cannot touch
    anything, so the hand body is placed at each frame's tracked pose (teleported, zero velocity, the
    retargeted joint angles) and the engine sees the frame (its FSM follows the hand), but physics does
    not step. From the first frame in which any of the hand body's collision shapes comes within
    :data:`NEAR_GUN_M` of the gun or the cradle (PyBullet closest points), the tracker drives the hand
    through physics (240 Hz, every frame) until the operation ends — the switch is one-way, so contacts
    are always fresh when the engine reads them.
    """

    def __init__(self, config: ShootingConfig, model, *, model_for=None):
        """``model`` : the hand model (its side is the tracked side); ``model_for`` : optional callable
        ``HandFrame -> HandModel`` choosing the model per frame (e.g. per calibrated hand id)."""
        from ..config import GraspConfig
        from ..objects import ObjectGeometry, load_object, resolve_object
        from ..rules import ObjectProps
        from ..units import mat_to_quat

        self.sim = Sim(SimConfig(solver_iterations=config.hand_solver_iterations))
        spec = resolve_object("gun")
        v = np.asarray(ObjectGeometry.from_spec(spec).mesh.vertices)
        gp, gR = grasp_palm_pose()
        P = np.eye(4)
        P[:3, :3], P[:3, 3] = gR, gp
        G = P @ nominal_palm2obj(spec.tool)
        self.gun = load_object(self.sim, spec, position=G[:3, 3], orientation=mat_to_quat(G[:3, :3]))
        # the cradle: a base under the slide, two rails along its sides (world axis-aligned: the designed
        # grasp and the palm pose are axis permutations)
        slide = (G[:3, :3] @ v[v[:, 2] >= SLIDE_Z_M].T).T + G[:3, 3]
        lo, hi = slide.min(axis=0), slide.max(axis=0)
        bottom = float(lo[2])
        cx, cy = (hi[0] + lo[0]) / 2, (hi[1] + lo[1]) / 2
        half_x, half_y = (hi[0] - lo[0]) / 2, (hi[1] - lo[1]) / 2
        boxes = [self.sim.add_box([half_x + CRADLE_CLEARANCE_M + RAIL_WIDTH_M, half_y, bottom / 2],
                                  [cx, cy, bottom / 2])]
        for side in (-1.0, 1.0):
            x = cx + side * (half_x + CRADLE_CLEARANCE_M + RAIL_WIDTH_M / 2)
            boxes.append(self.sim.add_box([RAIL_WIDTH_M / 2, half_y, RAIL_HEIGHT_M / 2],
                                          [x, cy, bottom + RAIL_HEIGHT_M / 2]))
        self.sim.step(RACK_SETTLE_STEPS)
        c = self.sim.client
        self._near_bodies = (self.gun.body_id, *boxes)
        self._saved = c.saveState()
        self._nbodies = c.getNumBodies()
        self.model, self._model_for = model, model_for
        self._grasp_config = GraspConfig(**config.engine) if config.engine else GraspConfig()
        m = spec.material
        self._gun_props = ObjectProps(mass=self.gun.mass, friction=m.friction, material=m.name)
        self.side = model.side
        self.gun_pose0 = self.gun.pose()
        self._fresh_operation()

    def _fresh_operation(self) -> None:
        from ..engine import GraspEngine
        from ..tracking import HandTracker

        model = self.model
        self.tracker = HandTracker(self.sim, self._model_for or (lambda h: model), sides=(model.side,))
        self.engine = GraspEngine(self.tracker, self._grasp_config)
        self.engine.register_object(self.gun.body_id, self._gun_props)
        self.events: list = []
        self.physics = False  # the hand has come near the gun: physics steps (one-way per operation)
        self.physics_from_s = None  # frame time of the first physics step (None: never near)

    def reset(self) -> None:
        """Back to the settled world for the next operation: the hand body and every constraint removed,
        the saved state restored, a new tracker and engine."""
        c = self.sim.client
        for i in reversed(range(c.getNumConstraints())):
            c.removeConstraint(c.getConstraintUniqueId(i))
        for body in self.tracker.bodies.values():
            c.removeBody(body.body)
        if c.getNumBodies() != self._nbodies:
            raise RuntimeError(f"hand world reset: expected {self._nbodies} bodies, found {c.getNumBodies()}")
        c.restoreState(self._saved)
        self._fresh_operation()

    def near_gun(self, body) -> bool:
        """Whether any part of the hand body (its collision shapes at their current pose) is within
        :data:`NEAR_GUN_M` of the gun or the cradle (PyBullet closest points, no stepping)."""
        c = self.sim.client
        return any(c.getClosestPoints(body.body, o, NEAR_GUN_M) for o in self._near_bodies)

    def step(self, frame) -> bool:
        """Track one frame, run the engine; True while the engine holds the gun."""
        if not self.physics:
            for h in frame.hands:
                if h.side != self.side:
                    continue
                # far so far: teleport the hand body to the tracked pose, then test the near-gun rule
                body = self.tracker.body_for(h)
                body.reset_to(h.palm_position, h.palm2world, body.model.retarget(h))
                if self.near_gun(body):
                    self.physics = True
                    self.physics_from_s = frame.timestamp
            if not self.physics:
                self.events += self.engine.step(frame)
                return self.engine.held(self.side) == self.gun.body_id
        self.tracker.step(frame)
        self.events += self.engine.step(frame)
        return self.engine.held(self.side) == self.gun.body_id

    def palm2obj(self) -> np.ndarray:
        body = self.tracker.bodies[self.side]
        pp, pq = body.palm_pose()
        op, oq = self.gun.pose()
        return invert(pose_matrix(pp, pq)) @ pose_matrix(op, oq)

    def close(self) -> None:
        self.sim.close()


# --- one subject × mode ---------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class TrialTick:
    """What a per-tick observer of :func:`run_trial` sees (``on_tick(tick)``; for rendering, logging).

    The observer must not change the worlds (it may read poses, contacts and render pictures: PyBullet's
    camera and queries do not step or perturb physics), so a trial with an observer gives the same records
    as one without.

    index : operation number (1-based) within the subject × mode; mode : "gesture" | "handle";
    t : simulated time since the operation's start signal (s); k : control tick number in the operation;
    event : "tick" (after the tick's physics step), "attach" (the engine just validated the grasp; the hand
    world is still open, before the grip carries to the arm), "shot" (just fired, ``shot`` filled) or
    "timeout" (the operation ended without a shot); arm : the :class:`ArmScene`; hand : the
    :class:`HandScene` while the gesture grasp phase runs, else None; frame : the tracking frame of the tick
    (gesture mode, else None); held : the arm carries the gun; shot : the operation's record
    (:func:`run_trial`'s shot record without subject/mode/index) on "shot" / "timeout".
    """

    index: int
    mode: str
    t: float
    k: int
    event: str
    arm: ArmScene
    hand: HandScene | None = None
    frame: object = None
    held: bool = False
    shot: dict | None = None


def start_offsets(config: ShootingConfig, subject: int) -> np.ndarray:
    """(shots, 2) start aim offsets (m, target u/v) of a subject — the same in both modes (common random
    numbers), from (seed, subject) only."""
    rng = np.random.default_rng(np.random.SeedSequence([config.seed, subject, 0x0FF]))
    r = rng.uniform(config.start_offset_min_m, config.start_offset_max_m, config.shots)
    a = rng.uniform(0.0, 2 * math.pi, config.shots)
    return np.stack([r * np.cos(a), r * np.sin(a)], axis=1)


def trial_rng(config: ShootingConfig, subject: int, mode: str) -> np.random.Generator:
    """The generator of one subject × mode, from (seed, subject, mode) only — never execution order."""
    return np.random.default_rng(np.random.SeedSequence([config.seed, subject, MODE_CODES[mode]]))


def run_trial(config: ShootingConfig, subject: int, mode: str, *, noisy: bool = True, subject_params=None,
              trace: list | None = None, on_tick=None) -> dict:
    """All operations of one subject in one mode. Returns ``{"subject", "mode", "shots": [record...],
    "sim_time_s", "wall_s", "subject_params"}``; a record is ``{subject, mode, index, time_s, ring,
    hit_x, hit_y, on_board, grasp_s, corrections, offset_m}`` (hit point in the target plane, m).

    ``on_tick`` : optional callable ``on_tick(TrialTick)``, called after every control tick and at each
    attach / shot / timeout (see :class:`TrialTick`); it must not change the worlds. Without it (the
    default) nothing else changes."""
    if mode not in MODES:
        raise ValueError(f"mode must be one of {list(MODES)}, got {mode!r}")
    t_wall = time.perf_counter()
    params = subject_params or config.population.sample(np.random.default_rng(subject_seed(config.seed, subject)))
    rng = trial_rng(config, subject, mode)
    offsets = start_offsets(config, subject)
    arm = ArmScene(config)
    hand_world = None
    sim_time = 0.0
    shots = []
    try:
        if mode == "handle":
            op = HandleOperator(params, rng, config.gamepad, rate_hz=config.rate_hz, noisy=noisy)
            for i in range(config.shots):
                rec = _handle_operation(config, arm, op, offsets[i], _tick_hook(on_tick, i + 1, mode))
                shots.append({"subject": subject, "mode": mode, "index": i + 1, **rec})
                sim_time += rec["time_s"]
        else:
            from ..hand import default_hand

            model = default_hand(config.hand_side)
            op = GestureOperator(params, model, rng, rate_hz=config.rate_hz, noise=config.tracking_noise,
                                 noisy=noisy)
            if config.grasp == "engine":
                hand_world = HandScene(config, model)  # one hand world per trial, reset per operation
            for i in range(config.shots):
                rec = _gesture_operation(config, arm, op, model, offsets[i], trace, _tick_hook(on_tick, i + 1, mode),
                                         hand_world=hand_world)
                shots.append({"subject": subject, "mode": mode, "index": i + 1, **rec})
                sim_time += rec["time_s"]
    finally:
        arm.close()
        if hand_world is not None:
            hand_world.close()
    return {"subject": subject, "mode": mode, "shots": shots, "sim_time_s": sim_time,
            "wall_s": time.perf_counter() - t_wall, "subject_params": params.to_dict()}


def _tick_hook(on_tick, index: int, mode: str):
    """``on_tick`` bound to one operation: ``hook(t, k, event, arm, hand, frame, held, shot)``; None without one."""
    if on_tick is None:
        return None
    return lambda t, k, event, arm, hand=None, frame=None, held=False, shot=None: on_tick(
        TrialTick(index, mode, float(t), int(k), event, arm, hand, frame, bool(held), shot))


def _substeps(sim: Sim, t_next: float) -> int:
    n = int((t_next - sim.time_s) / sim.config.timestep_s + 1e-9)
    return max(n, 0)


def _result(t, fired, grasp_s, corrections, offset) -> dict:
    hx = hy = None
    if fired is None:
        ring, on_board = 0, False
    else:
        shot, uv = fired
        ring, on_board = shot.ring, shot.on_board
        if uv is not None:
            hx, hy = float(uv[0]), float(uv[1])
    return {"time_s": round(float(t), 6), "ring": int(ring), "hit_x": hx, "hit_y": hy, "on_board": bool(on_board),
            "grasp_s": None if grasp_s is None else round(float(grasp_s), 6), "corrections": int(corrections),
            "offset_m": [round(float(x), 6) for x in offset]}


def _fire(arm: ArmScene):
    """The shot and its hit point in target (u, v) coordinates (None when it hit nothing)."""
    shot = arm.fire()
    return shot, (None if shot.point is None else arm.target.to_plane(shot.point))


def _handle_operation(config: ShootingConfig, arm: ArmScene, op: HandleOperator, offset, hook=None) -> dict:
    palm2obj = nominal_palm2obj(arm.tool)
    arm.mount(palm2obj, offset)
    pad = Gamepad(config.gamepad)
    seen = _Seen(config.visual_delay_s)
    T = arm.chain.fk(arm.q_cmd)
    u, v = arm.target.u, arm.target.v
    dt = 1.0 / config.rate_hz
    t0 = arm.sim.time_s
    op.begin(config.perception_floor_m, 0.0)
    k = 0
    while True:
        t = k * dt
        seen.push(t, arm.aim_error())
        inp = op.tick(t, seen.at(t))
        pad.push(t, inp)
        vel, fire = pad.output(t)
        if fire:
            shot = _fire(arm)
            pulses = sum(1 for _, s in op.log if s == "push")
            rec = _result(t, shot, None, pulses, offset)
            if hook is not None:
                hook(t, k, "shot", arm, held=True, shot=rec)
            return rec
        T = T.copy()
        T[:3, 3] += (vel[0] * u + vel[1] * v) * dt
        arm.track(T)
        k += 1
        arm.sim.step(_substeps(arm.sim, t0 + k * dt))
        if hook is not None:
            hook(k * dt, k, "tick", arm, held=True)
        if k * dt > config.max_operation_s:
            rec = _result(k * dt, None, None, 0, offset)
            if hook is not None:
                hook(k * dt, k, "timeout", arm, held=True, shot=rec)
            return rec


def _gesture_operation(config: ShootingConfig, arm: ArmScene, op, model, offset,
                       trace: list | None = None, hook=None, model_for=None, hand_world: HandScene | None = None
                       ) -> dict:
    """One gesture operation. ``op`` is the hand source: ``begin(scene, t0, holding=...)``, ``tick(t,
    seen_error_uv, grasped) -> HandFrame | None`` (None: no hand in view this tick) and ``log`` (a list of
    ``(t, state)``) — the simulated :class:`GestureOperator` or a recorded / live hand
    (:mod:`vgrasp.tasks.shooting_input`). ``model_for`` : optional per-frame hand model (see
    :class:`TriggerDetector`). ``hand_world`` : the trial's :class:`HandScene`, reset here for this
    operation and left open (the caller closes it); without it the operation builds and closes its own."""
    from ..leap.frame import Frame

    dt = 1.0 / config.rate_hz
    engine_grasp = config.grasp == "engine"
    own_world = engine_grasp and hand_world is None
    hand = None
    if engine_grasp:
        if hand_world is None:
            hand = HandScene(config, model, model_for=model_for)
        else:
            hand = hand_world
            hand.reset()
    try:
        palm2obj_nominal = nominal_palm2obj(arm.tool)
        grasp_p, grasp_R = grasp_palm_pose()
        mapper = CartesianMapper(config.mapping)
        W = config.mapping.axis_matrix_world
        uv_base = np.stack([arm.target.u, arm.target.v], axis=1)  # base = world on the arm side
        aim_to_hand = W.T @ uv_base / config.mapping.scale
        scene = GestureScene(HAND_REST_POSITION if engine_grasp else grasp_p,
                             HAND_REST_ROTATION if engine_grasp else grasp_R,
                             grasp_p, grasp_R, aim_to_hand, config.perception_floor_m,
                             approach=np.array([0.0, 0.0, APPROACH_M]))
        op.begin(scene, 0.0, holding=not engine_grasp)
        trig = TriggerDetector(model, model_for=model_for)
        seen = _Seen(config.visual_delay_s)
        delay = _Delay(config.gesture_latency_s)
        held = False
        grasp_s = None
        grasp_info = None
        t0 = arm.sim.time_s
        k = 0
        while True:
            t = k * dt
            if held:
                seen.push(t, arm.aim_error())
            hf = op.tick(t, seen.at(t) if held else None, held)
            frame = None
            if not held:
                frame = Frame(timestamp=t, frame_id=k, hands=() if hf is None else (hf,))
                attached = hand.step(frame) if hand is not None else hf is not None
                if attached and hf is not None:
                    # attached: the gun's pose relative to the palm carries over to the arm's flange
                    p2o = hand.palm2obj() if hand is not None else palm2obj_nominal
                    if hand is not None:
                        attach = next(e for e in hand.events if e.kind == "attach")
                        grasp_info = {"palm2obj": p2o, "explain": attach.explain}
                        if hook is not None:
                            hook(t, k, "attach", arm, hand, frame, False)
                        # the hand world is not needed while aiming: the grasp is held by the engine's
                        # constraint and the arm carries the gun (see docs/shooting.md, "Speed")
                        if own_world:
                            hand.close()
                        hand = None
                    arm.mount(p2o, offset)
                    # the arm world has stood still since the last operation (mount resets its state): its
                    # clock starts here
                    t0 = arm.sim.time_s - k * dt
                    mapper.engage(hf.palm_position, arm.chain.fk(arm.q_cmd))
                    delay = _Delay(config.gesture_latency_s)
                    seen = _Seen(config.visual_delay_s)
                    seen.push(t, arm.aim_error())
                    grasp_s = t
                    held = True
                    if trace is not None:
                        trace.append({"t": t, "grasp": grasp_info, "flange2obj_measured": arm.flange2obj_measured(),
                                      "flange2obj": arm.flange2obj.copy(), "log": op.log})
            fired = hf is not None and trig.update(hf)
            if held and hf is not None:
                res = mapper.update(hf.palm_position, hf.palm2world)
                delay.push(t, res.target, fired)
            T, fire = delay.pop(t)
            if T is not None:
                arm.track(T)
            if fire:
                shot = _fire(arm)
                moves = sum(1 for _, s in op.log if s == "move")
                if trace is not None and trace and trace[-1]["log"] is op.log:
                    trace[-1]["aim_at_shot"] = arm.aim_error()
                rec = _result(t, shot, grasp_s, moves, offset)
                if hook is not None:
                    hook(t, k, "shot", arm, hand, frame, held, rec)
                arm.flange2obj = None
                return rec
            k += 1
            if held:  # before the grasp the arm world has nothing to do: the arm waits, mount resets it
                arm.sim.step(_substeps(arm.sim, t0 + k * dt))
            if hook is not None:
                hook(k * dt, k, "tick", arm, hand, frame, held)
            if k * dt > config.max_operation_s:
                rec = _result(k * dt, None, grasp_s, 0, offset)
                if hook is not None:
                    hook(k * dt, k, "timeout", arm, hand, frame, held, rec)
                arm.flange2obj = None
                return rec
    finally:
        if hand is not None and own_world:
            hand.close()


def run_trial_task(config: dict, subject: int, mode: str) -> dict:
    """:func:`run_trial` from a config dict (:meth:`ShootingConfig.to_dict`) — the picklable runner task."""
    return run_trial(ShootingConfig.from_dict(config), subject, mode)


# --- the demo's full chain ------------------------------------------------------------------------------------------
#: The demo's chain: one simulated subject, gesture mode, 10 operations, the protocol's seed.
DEMO_SHOTS = 10


def demo_chain(out_dir, *, seed: int = 1, shots: int = DEMO_SHOTS) -> dict:
    """The full chain for ``vgrasp demo`` (issue 5 item 8): a simulated subject's virtual hand grasps the
    gun (the engine must attach it), the grasp carries to the Baxter arm's flange, the hand aims through
    the eq 11 mapping and fires ``shots`` times by the index-curl trigger gesture. Writes
    ``shooting_target.png`` (every hit) into ``out_dir``.

    Returns ``{"mode", "shots", "attached": [bool], "attach_fingers": [[str]], "rules_passed": [bool],
    "grip_offset_mm": [float] (measured palm→gun vs the designed grasp), "flange_error_mm": [float]
    (the arm's flange→gun vs palm→gun, in physics), "times_s", "rings", "mean_time_s", "mean_ring",
    "sim_s", "wall_s", "realtime_factor", "picture", "lines": [str] (a one-screen summary)}``.
    """
    from .shooting_report import target_image

    cfg = ShootingConfig(subjects=1, shots=shots, seed=seed, modes=("gesture",))
    trace: list = []
    t0 = time.perf_counter()
    r = run_trial(cfg, 0, "gesture", trace=trace)
    wall = time.perf_counter() - t0
    path = target_image(Path(out_dir), r["shots"], name="shooting_target.png")
    arm_tool = ArmScene.tool_spec()
    nominal = nominal_palm2obj(arm_tool)
    fingers, passed, grip_mm, flange_mm = [], [], [], []
    for tr in trace:
        ex = tr["grasp"]["explain"]
        fingers.append(list(ex["fingers"]))
        passed.append(bool(ex["rule1"]["pass"] and ex["rule2"]["pass"] and ex["anti_disturbance"]["pass"]))
        p2o = tr["grasp"]["palm2obj"]
        grip_mm.append(round(float(np.linalg.norm(p2o[:3, 3] - nominal[:3, 3])) * 1000, 2))
        flange_mm.append(round(float(np.linalg.norm(tr["flange2obj_measured"][:3, 3] - p2o[:3, 3])) * 1000, 3))
    times = [s["time_s"] for s in r["shots"]]
    rings = [s["ring"] for s in r["shots"]]
    out = {"mode": "gesture", "shots": len(times), "attached": [s["grasp_s"] is not None for s in r["shots"]],
           "attach_fingers": fingers, "rules_passed": passed, "grip_offset_mm": grip_mm,
           "flange_error_mm": flange_mm, "times_s": times, "rings": rings,
           "mean_time_s": float(np.mean(times)), "mean_ring": float(np.mean(rings)),
           "sim_s": r["sim_time_s"], "wall_s": wall, "realtime_factor": r["sim_time_s"] / wall,
           "picture": str(path)}
    n_att = sum(out["attached"])
    out["lines"] = [
        f"shooting chain (seed {seed}, one simulated subject, gesture mode, {len(times)} operations):",
        f"  grasp: engine attached the gun in {n_att}/{len(times)} operations, rules passed in "
        f"{sum(passed)}/{len(passed)}; fingers {', '.join(fingers[0]) if fingers else '-'}; measured grip "
        f"within {max(grip_mm, default=0):.1f} mm of the designed one",
        f"  arm: grip carried to the Baxter flange (flange→gun = palm→gun within "
        f"{max(flange_mm, default=0):.3f} mm in physics), eq 11 incremental mapping",
        "  times s: " + " ".join(f"{t:.1f}" for t in times),
        "  rings:   " + " ".join(str(x) for x in rings),
        f"  mean {out['mean_time_s']:.2f} s, mean ring {out['mean_ring']:.1f}; {out['sim_s']:.1f} s simulated in "
        f"{wall:.1f} s ({out['realtime_factor']:.1f}x real time)",
        f"  target picture: {path}",
    ]
    return out


# --- the benchmark -------------------------------------------------------------------------------------------------
def bench_shoot(shots: int = 10, seed: int = 1) -> dict:
    """A 10-shot trial per mode, headless: simulated time / wall time.

    Returns ``{"shoot_realtime_factor": float (both modes together), "shoot_realtime_factor_gesture",
    "shoot_realtime_factor_handle", "shoot_sim_s", "shoot_wall_s"}``.
    """
    cfg = ShootingConfig(subjects=1, shots=shots, seed=seed)
    # warm-up outside the timing: first-use costs (imports, the arm URDF and the object caches)
    ArmScene(cfg).close()
    out = {}
    sim_total = wall_total = 0.0
    for mode in MODES:
        t0 = time.perf_counter()
        r = run_trial(cfg, 0, mode)
        wall = time.perf_counter() - t0
        out[f"shoot_realtime_factor_{mode}"] = r["sim_time_s"] / wall
        sim_total += r["sim_time_s"]
        wall_total += wall
    out["shoot_realtime_factor"] = sim_total / wall_total
    out["shoot_sim_s"] = sim_total
    out["shoot_wall_s"] = wall_total
    return out


__all__ = ["ShootingConfig", "ArmScene", "HandScene", "TriggerDetector", "TrialTick", "run_trial", "start_offsets",
           "trial_rng", "nominal_palm2obj", "grasp_palm_pose", "bench_shoot", "run_trial_task", "demo_chain", "MODES"]
