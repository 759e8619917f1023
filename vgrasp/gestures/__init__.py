"""Per-frame hand recognition.

* :mod:`vgrasp.gestures.grab` — seed 001: grab / pinch values, the grasp FSM with hysteresis, snapback.
* :mod:`vgrasp.gestures.poses`, :mod:`vgrasp.gestures.actions` — seed 000: the gesture table,
  stable recognition and action generation.
"""
