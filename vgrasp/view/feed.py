"""What the browser view is sent: the scene's shapes once, then poses, tracked joints and contacts per frame.

Messages (docs/view.md):

- ``{"type": "scene", "nodes": [...], "shapes": [...], "max_events": int}`` (JSON text, once, and again when a
  hand body appears; ``max_events``: the page's event log length, :data:`VIEW_EVENTS`): a *node* is one rigid
  part (a body's base or one of its links) whose pose the frames carry; a *shape* is a visual shape of a node
  (box, sphere, capsule, cylinder, plane, or a mesh as base64 float32 vertices and uint32 faces) with its
  transform relative to the node's centre-of-mass frame and its colour;
- a frame (binary, little-endian float32): :data:`HEADER_FLOATS` header floats ``[version, t, frame, nodes,
  ghost points, contacts, paused, 0]``, then 7 floats per node (position m, quaternion xyzw: the PyBullet
  centre-of-mass frame), 3 per tracked-hand point (:data:`GHOST_POINTS` per side, right then left, NaN when
  that hand is absent: the palm then the 20 recorded joints, finger by finger), 6 per contact (point on the
  object, normal on the object, m);
- ``{"type": "state", ...}`` (JSON text, when it changes): per side the FSM state, the held object and the
  rules' verdict and reasons (the engine's explain record); ``{"type": "events", "events": [...]}``: new
  engine event records, each with its ``seq`` (a client that connects late gets the last :data:`VIEW_EVENTS`).

:class:`ViewFeed` keeps the latest of each for the server (latest frame wins) and, with ``keep=True``,
every frame for an export; the session calls :meth:`ViewFeed.publish` after each frame. The page can only
pause, resume and step (:meth:`ViewFeed.command`); anything else it sends is counted and ignored.
"""
from __future__ import annotations

import base64
import collections
import json
import struct
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from ..summary import Quantiles

#: Version of the binary frame layout (first header float).
FRAME_VERSION = 1
#: Header floats of a binary frame.
HEADER_FLOATS = 8
#: Tracked-hand points per side: the palm centre and the 20 recorded joints (5 fingers x 4 bone ends).
GHOST_POINTS = 21
#: Sides a frame carries tracked joints for, in order.
GHOST_SIDES = ("right", "left")
#: At most this many contact points per frame (two hands on one object: ~20 in the measured grasps).
MAX_CONTACTS = 64
#: PyBullet geometry type numbers (pybullet.GEOM_*) -> the page's shape names.
GEOMETRY = {2: "sphere", 3: "box", 4: "cylinder", 5: "mesh", 6: "plane", 7: "capsule"}
#: Commands the page may send.
COMMANDS = ("pause", "resume", "step")
#: Events the feed keeps for a page (the latest; a page that connects late gets these, and its log shows at
#: most these): a live session runs for hours and its event list must not grow with it. Judgement: a grasp
#: of the shared recordings makes 10-13 events (gesture, attach, rules_failing..., release, snapback), so
#: 200 keeps the last ~15 grasps, several screens of the page's log. An export (``keep=True``) keeps every
#: event of its (finite) run.
VIEW_EVENTS = 200
#: Roles of bodies nothing moves (scene files' ground and table): their poses are read once per scene.
STATIC_ROLES = ("ground", "table")
_BASE, _LINKS, _STATIC = 0, 1, 2  # kinds of the per-frame read-out's steps (ViewFeed._bind)
_GHOST_INDEX = {side: i for i, side in enumerate(GHOST_SIDES)}
#: Publish wall times are added to :attr:`ViewFeed.publish_s` in batches of this many (one
#: ``Quantiles.add`` per frame cost about as much as the frame's contacts read).
_TIMES_BATCH = 256


def _b64(a: np.ndarray) -> str:
    return base64.b64encode(np.ascontiguousarray(a).tobytes()).decode("ascii")


_MESHES: dict = {}


def _mesh(path: str, scale) -> dict:
    """A mesh file's triangles as base64 float32 vertices / uint32 faces (cached per file and scale)."""
    key = (path, tuple(scale))
    if key not in _MESHES:
        import trimesh

        m = trimesh.load(path, force="mesh", process=False)
        v = (np.asarray(m.vertices, dtype=np.float64) * np.asarray(scale, dtype=np.float64)).astype("<f4")
        _MESHES[key] = {"v": _b64(v), "f": _b64(np.asarray(m.faces, dtype="<u4"))}
    return _MESHES[key]


def describe(session) -> tuple[dict, list[tuple[int, int]]]:
    """The scene message of a session's world and its node list ``[(body, link)]`` (link -1 = base)."""
    c = session.sim.client
    roles: dict[int, tuple[str, str]] = {}
    sc = session.scene
    if sc is not None:
        if sc.ground is not None:
            roles[sc.ground] = ("ground", "ground")
        if sc.table is not None:
            roles[sc.table] = ("table", "table")
        for o in sc.objects:
            roles[o.body_id] = ("fixed" if o.entry.fixed else "object", o.name)
    roles.update(getattr(session, "view_roles", {}))
    for side, hb in sorted(session.tracker.bodies.items()):
        roles[hb.body] = ("hand", side)
    nodes: list[tuple[int, int]] = []
    node_docs: list[dict] = []
    shapes: list[dict] = []
    for body in sorted(roles):
        role, name = roles[body]
        for vs in c.getVisualShapeData(body):
            link, geom, dims, fname, lpos, lorn, rgba = vs[1], vs[2], vs[3], vs[4], vs[5], vs[6], vs[7]
            key = (body, link)
            if key not in nodes:
                nodes.append(key)
                node_docs.append({"body": body, "link": link, "role": role, "name": name})
            # the visual frame is given in the link frame, the poses sent are of the centre-of-mass frame
            ipos, iorn = c.getDynamicsInfo(body, link)[3:5]
            inv = c.invertTransform(ipos, iorn)
            pos, orn = c.multiplyTransforms(inv[0], inv[1], lpos, lorn)
            shape = {"node": nodes.index(key), "geom": GEOMETRY.get(geom, "unknown"), "dims": list(dims),
                     "local": list(pos) + list(orn), "rgba": [round(x, 4) for x in rgba]}
            if role == "ground":
                shape["geom"] = "plane"
            elif shape["geom"] == "mesh":
                shape["mesh"] = _mesh(fname.decode() if isinstance(fname, bytes) else fname, dims)
            shapes.append(shape)
    return {"type": "scene", "nodes": node_docs, "shapes": shapes, "max_events": VIEW_EVENTS}, nodes


def _f32(values) -> bytes:
    """Python floats as little-endian float32 bytes in one call (``struct``: 4 µs for a tabletop frame's
    ~300 floats against 13 µs for numpy arrays made per part and joined, measured on this machine); a finite
    value beyond float32's range becomes inf, as numpy makes it."""
    try:
        return struct.pack(f"<{len(values)}f", *values)
    except OverflowError:
        return np.asarray(values, "<f4").tobytes()


#: Byte offset of the header's paused flag (float32 number 6) in a packed frame.
_PAUSED_AT = 6 * 4


def pack_frame(t: float, index: int, poses, ghost: np.ndarray, contacts, paused: bool = False) -> bytes:
    """One binary frame (the module doc's layout): ``poses`` 7 floats per node (a list), ``ghost`` (sides, 21,
    3), ``contacts`` 6 floats per contact (a list; at most :data:`MAX_CONTACTS` kept)."""
    n_contacts = min(len(contacts) // 6, MAX_CONTACTS)
    ghost = np.asarray(ghost, dtype="<f4")
    head = [FRAME_VERSION, t, index, len(poses) // 7, ghost.size // 3, n_contacts, float(paused), 0.0]
    return b"".join((_f32(head + list(poses)), ghost.tobytes(), _f32(list(contacts[: 6 * n_contacts]))))


def _same_key(a, b) -> bool:
    """Whether two :meth:`ViewFeed._key` tuples hold the same things (records compared by identity)."""
    return (a is not None and b is not None and len(a) == len(b)
            and all(x[0] == y[0] and x[1] is y[1] and x[2] == y[2] and x[3] is y[3] for x, y in zip(a, b)))


@dataclass
class World:
    """What the feed reads of a frame loop that is not a :class:`~vgrasp.session.Session` (the demo): its
    Sim, tracker and engine, and the roles of its other bodies ``{body: (role, name)}`` (role ``object``,
    ``table``, ``ground`` or ``fixed``)."""

    sim: object
    tracker: object
    engine: object
    view_roles: dict
    scene = None

    @property
    def names(self) -> dict:
        return {b: name for b, (_, name) in self.view_roles.items()}

    def event_dicts(self, events) -> list[dict]:
        out = []
        for e in events:
            d = e.to_dict()
            if e.object is not None:
                d["object_name"] = self.names.get(e.object)
            out.append(d)
        return out


@dataclass
class Kept:
    """A run as the export plays it back: the scene, every frame, the state changes and the events (each
    with the index of the frame it came with)."""

    scene: dict | None = None
    frames: list = field(default_factory=list)  # bytes
    states: list = field(default_factory=list)  # (frame index, state dict)
    events: list = field(default_factory=list)  # (frame index, event dict)
    target: list | None = None  # world point (m) the page's camera looks at (None: the hand's usual place)


class ViewFeed:
    """The latest scene, frame, state and events of a session, for a server and optionally an export.

    Parameters
    ----------
    keep : bool
        Keep every frame (:attr:`kept`) for :func:`vgrasp.view.export.export_html`.
    pace : bool
        Step no faster than the frames' own clock (a replay watched in the browser); pausing stops the
        clock.
    """

    def __init__(self, *, keep: bool = False, pace: bool = False):
        self.keep = keep
        self.pace = pace
        self.kept = Kept() if keep else None
        self.scene: dict | None = None
        self.scene_version = 0
        self.latest: bytes | None = None
        self.frame_no = 0
        #: Bumped whenever ``latest`` changes: a new frame, or the page's pause marked in the last one (so a
        #: page sees its pause at once, even when the session has no further frame to publish).
        self.frame_version = 0
        self._state_key: tuple | None = None  # what the state message is made of, by reference (see _key)
        self._state_doc: tuple = (None, None)  # (key, the state message made of it)
        self._names: dict = {}
        self.state_version = 0
        #: The latest :data:`VIEW_EVENTS` event records, each with its ``"seq"`` (0, 1, ...: its place among all
        #: the events of the run, so a reader can tell which ones it has not seen: :meth:`events_since`).
        self.events: collections.deque = collections.deque(maxlen=VIEW_EVENTS)
        self.events_total = 0  # events published so far (the next one's seq)
        self.refused = 0  # page messages that were not a known command
        self.publish_s = Quantiles()  # wall time of each publish (the view's cost per frame), bounded memory
        self._nodes: list[tuple[int, int]] = []
        self._times: list[float] = []  # publish wall times not yet in publish_s
        self._ghost_nan = np.full((len(GHOST_SIDES), GHOST_POINTS, 3), np.nan, dtype="<f4")
        self._bodies: tuple = ()
        self._t0: float | None = None
        self._pace0: tuple[float, float] | None = None  # (wall, frame t) pacing origin
        self._paused = False
        self._steps = 0
        self._cond = threading.Condition()

    # -- the page's commands ---------------------------------------------------------------------
    def command(self, text) -> bool:
        """Apply a page message ``{"cmd": "pause" | "resume" | "step"}``; anything else is refused (False)."""
        try:
            msg = json.loads(text) if isinstance(text, (str, bytes)) and len(text) <= 256 else None
        except ValueError:
            msg = None
        cmd = msg.get("cmd") if isinstance(msg, dict) else None
        if cmd not in COMMANDS:
            self.refused += 1
            return False
        with self._cond:
            if cmd == "pause":
                self._paused = True
            elif cmd == "resume":
                self._paused = False
                self._pace0 = None
            else:
                self._paused = True
                self._steps += 1
            if self.latest is not None:  # the last frame's header says paused or not (its float 6)
                self.latest = self.latest[:_PAUSED_AT] + struct.pack("<f", float(self._paused)) + self.latest[_PAUSED_AT + 4:]
                self.frame_version += 1
                self.state_version += 1  # the state message carries "paused" too
            self._cond.notify_all()
        return True

    @property
    def paused(self) -> bool:
        return self._paused

    # -- the session's side ----------------------------------------------------------------------
    def publish(self, session, frame, events) -> None:
        """Take this frame's world (after physics and engine); wait while the page has it paused."""
        t_start = time.perf_counter()
        bodies = tuple(sorted(hb.body for hb in session.tracker.bodies.values()))
        if self.scene is None or bodies != self._bodies:
            self.scene, self._nodes = describe(session)
            self._bodies = bodies
            self._bind(session)
            self._names = session.names
            self.scene_version += 1
            if self.kept is not None:
                self.kept.scene = self.scene
        if self._t0 is None:
            self._t0 = frame.timestamp
        self.latest = self.pack(session, frame)
        self.frame_no += 1
        self.frame_version += 1
        key = self._key(session)
        if not _same_key(key, self._state_key):
            self._state_key = key
            self.state_version += 1
            if self.kept is not None:
                state = self.state
                if not self.kept.states or self.kept.states[-1][1] != state:
                    self.kept.states.append((self.frame_no - 1, state))
        if events:
            new = session.event_dicts(events)
            for i, d in enumerate(new, self.events_total):
                d["t_view"] = round(d["t"] - self._t0, 4)
                d["seq"] = i
            self.events.extend(new)
            self.events_total += len(new)  # after the deque has them: a reader never sees a total it cannot get
            if self.kept is not None:
                self.kept.events.extend((self.frame_no - 1, d) for d in new)
        if self.kept is not None:
            self.kept.frames.append(self.latest)
        self._times.append(time.perf_counter() - t_start)
        if len(self._times) >= _TIMES_BATCH:
            self._flush_times()
        self._hold(frame.timestamp)

    def events_since(self, seq: int) -> tuple[list[dict], int]:
        """The kept events from number ``seq`` on (those older than the kept ones are gone) and the number
        to ask from next time; safe from another thread (one atomic copy of the deque)."""
        kept = list(self.events)
        return [d for d in kept if d["seq"] >= seq], (kept[-1]["seq"] + 1 if kept else seq)

    def _hold(self, t: float) -> None:
        with self._cond:
            while self._paused and self._steps == 0:
                self._cond.wait(0.1)
            if self._steps:
                self._steps -= 1
                self._pace0 = None
        if self.pace:
            now = time.perf_counter()
            if self._pace0 is None:
                self._pace0 = (now, t)
            ahead = (t - self._pace0[1]) - (now - self._pace0[0])
            if ahead > 0:
                time.sleep(ahead)

    def _bind(self, session) -> None:
        """The per-frame read-out, bound once per scene, in node order: a base is read per frame, or taken
        from the session's ``object_poses`` (the objects' poses it read this frame), or, for the ground
        and the table (static: nothing moves them), read here once; the links that are nodes of one body
        are read with one getLinkStates call."""
        c = session.sim.client
        self._base_pose = c.getBasePositionAndOrientation
        self._link_states = c.getLinkStates
        self._contact_points = c.getContactPoints
        self._known = getattr(session, "object_poses", None)
        dynamics = c.getDynamicsInfo
        plan: list = []  # (kind, body, links | pose): kind BASE, LINKS or STATIC
        for (body, link), doc in zip(self._nodes, self.scene["nodes"]):
            if link < 0:
                if doc["role"] in STATIC_ROLES and dynamics(body, -1)[0] == 0.0:  # mass 0: static
                    p, q = self._base_pose(body)
                    plan.append((_STATIC, body, [*p, *q]))
                else:
                    plan.append((_BASE, body, None))
            elif plan and plan[-1][0] == _LINKS and plan[-1][1] == body:
                plan[-1][2].append(link)
            else:
                plan.append((_LINKS, body, [link]))
        self._plan = plan

    def pack(self, session, frame) -> bytes:
        """The binary frame (see the module doc)."""
        poses: list = []
        add = poses.extend
        known = self._known
        for kind, body, what in self._plan:
            if kind == _BASE:
                p, q = (known.get(body) if known else None) or self._base_pose(body)
                add(p)
                add(q)
            elif kind == _LINKS:
                # the links' centre-of-mass frames (getLinkStates' first two entries) as the last
                # stepSimulation left them: no forward kinematics recomputed (docs/view.md)
                for st in self._link_states(body, what):
                    add(st[0])
                    add(st[1])
            else:
                add(what)
        ghost = self._ghost_nan.copy()
        for h in frame.hands:
            i = _GHOST_INDEX.get(h.side)
            if i is not None:
                ghost[i, 0] = h.palm_position
                ghost[i, 1:] = np.reshape(h.joints, (-1, 3))[: GHOST_POINTS - 1]
        contacts: list = []
        for body in self._bodies:
            for pt in self._contact_points(bodyA=body):
                contacts.extend(pt[6])
                contacts.extend(pt[7])
        return pack_frame(frame.timestamp - (self._t0 or frame.timestamp), self.frame_no, poses, ghost, contacts,
                          self._paused)

    def _key(self, session) -> tuple:
        """Per side (side, FSM state, held body, the engine's latest Explain record): what the state message
        is made of, read by reference. The message itself (with the rules' reasons in words, formatted
        from the frozen record) is made by :attr:`state` when a client or an export reads it, not per
        frame: the reasons carry measured angles and forces, so the texts change nearly every frame in
        contact, and at 110 Hz most of them would be formatted for nobody (docs/view.md)."""
        eng = session.engine
        out = []
        for side in session.tracker.bodies:
            s = eng.sides.get(side)
            out.append((side, None if s is None else s.fsm.state, None if s is None else s.held,
                        eng.last_explain.get(side)))
        return tuple(out)

    @property
    def state(self) -> dict | None:
        """The ``{"type": "state"}`` message of the latest frame (None before any frame)."""
        key = self._state_key
        made_of, doc = self._state_doc
        if key is None or made_of is key:
            return doc if key is not None else None
        sides = {}
        for side, st, held, ex in key:
            sides[side] = {"state": None if st is None else f"{st.value} ({st.code})",
                           "held": None if held is None else self._names.get(held, str(held)),
                           "grasped": None if ex is None else bool(ex.grasped),
                           "reasons": [] if ex is None else list(ex.reasons)}
        doc = {"type": "state", "sides": sides}
        self._state_doc = (key, doc)
        return doc

    def view_cost_us(self) -> float | None:
        """Median wall time of :meth:`publish` (µs), or None before any frame."""
        self._flush_times()
        return round(self.publish_s.median() * 1e6, 2) if self.frame_no else None

    def _flush_times(self) -> None:
        if self._times:
            self.publish_s.add(self._times)
            self._times = []


__all__ = ["COMMANDS", "FRAME_VERSION", "GHOST_POINTS", "GHOST_SIDES", "HEADER_FLOATS", "MAX_CONTACTS", "VIEW_EVENTS", "Kept",
           "ViewFeed", "World", "describe", "pack_frame"]
