"""The interactive window's loop and keys, driven through a DIRECT client with scripted key presses."""
import pybullet
import pytest

from vgrasp.errors import InputError
from vgrasp.render.overlay import GHOST_RGB
from vgrasp.render.runs import demo_run
from vgrasp.render.window import KEY_GHOST, KEY_PAUSE, KEY_QUIT, KEY_STEP, run_window
from vgrasp.sim.world import Sim

GHOST = [c / 255.0 for c in GHOST_RGB]


def _scripted(script):
    """A Sim whose keyboard plays ``script`` ({poll index: key}) and which records debug lines."""
    holder = {}

    def make():
        sim = Sim()
        polls = [0]
        lines = []
        real_line = sim.client.addUserDebugLine

        def keys():
            j = polls[0]
            polls[0] += 1
            return {script[j]: pybullet.KEY_WAS_TRIGGERED} if j in script else {}

        def line(a, b, **kw):
            lines.append((polls[0], list(a), list(b), kw.get("lineColorRGB")))
            return real_line(a, b, **kw)

        sim.client.getKeyboardEvents = keys
        sim.client.addUserDebugLine = line
        holder.update(polls=polls, lines=lines)
        return sim

    return make, holder


def test_pause_step_quit(monkeypatch):
    monkeypatch.setenv("DISPLAY", ":99")
    make, _ = _scripted({3: KEY_PAUSE, 6: KEY_STEP, 10: KEY_QUIT})
    r = run_window(demo_run, realtime=False, gui_sim=make)
    assert r == {"frames": 4, "quit": True}  # 3 frames, paused, one step, quit


def test_ghost_toggle(monkeypatch):
    monkeypatch.setenv("DISPLAY", ":99")
    make, h = _scripted({5: KEY_GHOST, 20: KEY_QUIT})
    r = run_window(demo_run, realtime=False, gui_sim=make)
    assert r["frames"] == 20

    def ghost_drawn(poll):
        return sum(1 for p, a, b, rgb in h["lines"] if p == poll and rgb == GHOST and a != b)

    assert all(ghost_drawn(p) == 23 for p in range(1, 6))  # 23 bones per hand while on
    assert all(ghost_drawn(p) == 0 for p in range(6, 21))  # off after the key


def test_window_without_display(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr("sys.platform", "linux")
    with pytest.raises(InputError, match="no display"):
        run_window(demo_run, gui_sim=lambda: pytest.fail("must not open a window without a display"))
