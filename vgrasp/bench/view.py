"""The browser view's cost per frame in the session's thread (``view_us``), against ``raw_step_us``.

The session (:class:`vgrasp.session.Session`, the tabletop scene: five objects, a table and the ground, so
more parts to send than the demo scenes) steps the frame pipeline's scripted reach-grasp-lift-open frames with
a :class:`~vgrasp.view.feed.ViewFeed` served by a running :class:`~vgrasp.view.server.ViewServer`; only
:meth:`ViewFeed.publish` is timed (link and object poses, tracked joints, contacts, the FSM state and the
rules' reasons, events, waking the server's loop). Sending to browsers happens on the server's own thread and
is not part of it. CPU time of the session's thread, fastest of :data:`~vgrasp.bench.frame.REPEATS` repeats, as the
frame benchmark. ``view_ratio = view_us / raw_step_no_engine_us`` is added by :func:`vgrasp.bench.run_all`
(target ≤ 0.10, docs/view.md).
"""
from __future__ import annotations

import time

import numpy as np

from ..hand import default_hand
from ..operators.scripted import ReachGrasp, reach_grasp_frames
from ..session import Session
from ..view.feed import ViewFeed
from ..view.server import ViewServer
from .frame import REPEATS, TRACKING_HZ

#: CPU time of the session's thread alone: the server's loop runs in a thread of its own (its sending is
#: the browsers' cost, not the session's); the frame benchmark's process clock would count it too.
_clock = time.thread_time

#: The scene the view benchmark runs in (shipped: objects/scenes/tabletop.toml).
VIEW_SCENE = "tabletop"


def bench_view() -> dict:
    """``view_us`` (µs per frame of ``ViewFeed.publish``), ``view_frames``, ``view_nodes``, ``view_frame_bytes``."""
    model = default_hand("right")
    frames = list(reach_grasp_frames(model, ReachGrasp(rate_hz=TRACKING_HZ)))
    best = np.inf
    for _ in range(REPEATS):
        feed = ViewFeed()
        spent = [0.0]
        publish = feed.publish

        def timed(session, frame, events, publish=publish, spent=spent):
            t = _clock()
            publish(session, frame, events)
            spent[0] += _clock() - t

        feed.publish = timed
        with ViewServer(feed), Session(lambda h: model, scene=VIEW_SCENE, sides=("right",), view=feed) as s:
            for fr in frames:
                s.step(fr)
        best = min(best, spent[0])
    return {"view_us": round(best / len(frames) * 1e6, 2), "view_frames": len(frames),
            "view_nodes": len(feed.scene["nodes"]), "view_frame_bytes": len(feed.latest)}
