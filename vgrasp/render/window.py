"""An interactive window: the run in PyBullet's GUI with the same overlays as the videos.

Overlays are PyBullet debug items: the ghost hand's bones as lines, contact normals as lines
with a dot, the FSM and rule state as text above the scene. Keys (PyBullet GUI window focused):
``space`` pause / resume, ``n`` one frame while paused, ``g`` ghost hand on / off, ``q`` quit.

Without a display (no ``DISPLAY`` / ``WAYLAND_DISPLAY`` on Linux) :func:`require_display` raises
:class:`~vgrasp.errors.InputError` with one line saying so and what to do instead; nothing is
started (PyBullet's GUI would otherwise abort the process).
"""
from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable

import numpy as np
import pybullet

from ..errors import InputError
from .overlay import GHOST_RGB, ghost_segments, status_lines
from .snapshot import NORMAL_ARROW_M

#: Keys (ASCII codes as PyBullet reports them).
KEY_PAUSE = ord(" ")
KEY_STEP = ord("n")
KEY_GHOST = ord("g")
KEY_QUIT = ord("q")
#: Debug line widths (px) and the text size of the status lines (PyBullet text units).
GHOST_LINE_WIDTH = 2.0
NORMAL_LINE_WIDTH = 3.0
TEXT_SIZE = 1.2
#: Status text placement: above the head camera's target (m) and the spacing of its lines (m).
TEXT_HEIGHT_M = 0.12
TEXT_LINE_M = 0.018
#: Poll interval of the keyboard while paused (s).
PAUSE_POLL_S = 0.02
#: Most contact arrows kept as debug items (5 fingers + palm per hand, two hands).
MAX_ARROWS = 12
NO_DISPLAY_MESSAGE = ("no display for the interactive window (DISPLAY is not set); "
                      "render to a file instead: vgrasp render SOURCE --out run.mp4")


def display_available(environ=None) -> bool:
    """Whether a GUI window can open: on Linux/BSD an X11 or Wayland display must be set."""
    env = os.environ if environ is None else environ
    if sys.platform in ("win32", "darwin"):
        return True
    return bool(env.get("DISPLAY") or env.get("WAYLAND_DISPLAY"))


def require_display(environ=None) -> None:
    """Raise :class:`InputError` (one line) when :func:`display_available` is false."""
    if not display_available(environ):
        raise InputError(NO_DISPLAY_MESSAGE)


def _rgb01(rgb) -> list[float]:
    return [c / 255.0 for c in rgb]


class _Overlay:
    """Debug items reused frame to frame (replaceItemUniqueId), so the window does not flicker."""

    def __init__(self, client):
        self.c = client
        self.ghost: list[int] = []
        self.arrows: list[int] = []
        self.text: list[int] = []

    def _line(self, ids: list, i: int, a, b, rgb, width) -> None:
        kw = {"lineColorRGB": rgb, "lineWidth": width}
        if i < len(ids):
            self.c.addUserDebugLine(list(a), list(b), replaceItemUniqueId=ids[i], **kw)
        else:
            ids.append(self.c.addUserDebugLine(list(a), list(b), **kw))

    def _hide(self, ids: list, start: int) -> None:
        for j in range(start, len(ids)):
            self.c.addUserDebugLine([0, 0, 0], [0, 0, 0], replaceItemUniqueId=ids[j])

    def draw(self, run, frame, ghost: bool) -> None:
        i = 0
        if ghost and frame is not None:
            for hand in frame.hands:
                for a, b in ghost_segments(hand):
                    self._line(self.ghost, i, a, b, _rgb01(GHOST_RGB), GHOST_LINE_WIDTH)
                    i += 1
        self._hide(self.ghost, i)
        k = 0
        lines = []
        for side in run.engine.tracker.bodies:
            for fc in run.engine.contacts(side).values():
                for p, n in zip(np.asarray(fc.points), np.asarray(fc.normals)):
                    if k < MAX_ARROWS:
                        self._line(self.arrows, k, p, p + NORMAL_ARROW_M * n, [0.1, 0.8, 0.1], NORMAL_LINE_WIDTH)
                        k += 1
            lines.extend(status_lines(run.engine, side))
        self._hide(self.arrows, k)
        base = np.asarray(run.camera.target, float) + [0, 0, TEXT_HEIGHT_M]
        for j, line in enumerate(lines):
            pos = (base - [0, 0, j * TEXT_LINE_M]).tolist()
            kw = {"textColorRGB": [0.1, 0.1, 0.1], "textSize": TEXT_SIZE}
            if j < len(self.text):
                self.c.addUserDebugText(line, pos, replaceItemUniqueId=self.text[j], **kw)
            else:
                self.text.append(self.c.addUserDebugText(line, pos, **kw))
        for j in range(len(lines), len(self.text)):
            self.c.addUserDebugText("", base.tolist(), replaceItemUniqueId=self.text[j])


def run_window(make_run: Callable, *, ghost: bool = True, realtime: bool = True,
               gui_sim: Callable | None = None) -> dict:
    """Open the GUI, build the run in it (``make_run(sim)``) and play it until its end or ``q``.

    Returns ``{"frames": stepped, "quit": bool}``. Raises :class:`InputError` without a display.
    """
    require_display()
    from ..sim.world import Sim

    sim = (gui_sim or (lambda: Sim(gui=True)))()
    try:
        c = sim.client
        run = make_run(sim)
        cam = run.camera
        fwd = np.asarray(cam.target, float) - np.asarray(cam.eye, float)
        dist = float(np.linalg.norm(fwd))
        yaw = float(np.degrees(np.arctan2(fwd[1], fwd[0]))) - 90.0
        pitch = float(np.degrees(np.arcsin(fwd[2] / dist)))
        c.resetDebugVisualizerCamera(dist, yaw, pitch, list(cam.target))
        overlay = _Overlay(c)
        paused, quit_ = False, False
        i, n = 0, len(run.frames)
        wall0, t0 = time.perf_counter(), run.frames[0].timestamp if n else 0.0
        while i < n and not quit_:
            keys = c.getKeyboardEvents()
            trig = {k for k, v in keys.items() if v & pybullet.KEY_WAS_TRIGGERED}
            if KEY_QUIT in trig:
                quit_ = True
                break
            if KEY_GHOST in trig:
                ghost = not ghost
                if i > 0:
                    overlay.draw(run, run.frames[i - 1], ghost)
            if KEY_PAUSE in trig:
                paused = not paused
                wall0, t0 = time.perf_counter(), run.frames[i].timestamp
            advance = (not paused) or KEY_STEP in trig
            if advance:
                fr = run.frames[i]
                run.step(fr)
                overlay.draw(run, fr, ghost)
                i += 1
                if realtime and not paused:
                    lag = (fr.timestamp - t0) - (time.perf_counter() - wall0)
                    if lag > 0:
                        time.sleep(lag)
            else:
                time.sleep(PAUSE_POLL_S)
        return {"frames": i, "quit": quit_}
    finally:
        sim.close()
