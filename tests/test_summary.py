"""Bounded summaries (vgrasp.summary), the streamed own-format reader and the bounded calibration sample."""
from __future__ import annotations

import math
import tracemalloc

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import recording
from test_leap_playback import rec  # one cache of the parsed shared recordings
from vgrasp.errors import InputError
from vgrasp.hand import calibrate, default_hand, group_hands
from vgrasp.hand.calibrate import CalibrationSample
from vgrasp.leap.compare import frames_equal
from vgrasp.leap.frame import Frame
from vgrasp.leap.playback import Recording, StreamedRecording, open_recording, read_recording
from vgrasp.leap.recording import RecordingWriter
from vgrasp.summary import BIN_RATIO, LOW, Agreement, Quantiles

KEYS = {"median": "median", "p95": 0.95, "max": "max"}
values = st.lists(st.floats(0, 1e4, allow_nan=False), min_size=1, max_size=300)


@settings(max_examples=80, deadline=None)
@given(values, st.integers(1, 40))
def test_exact_while_the_values_fit(xs, chunk):
    q = Quantiles(exact_values=len(xs))
    for i in range(0, len(xs), chunk):
        q.add(xs[i : i + chunk])
    a = np.array(xs)
    assert q.exact and q.summary(KEYS) == {"median": round(float(np.median(a)), 4),
                                           "p95": round(float(np.percentile(a, 95)), 4), "max": round(a.max(), 4)}


@settings(max_examples=80, deadline=None)
@given(st.lists(st.floats(LOW, 1e4, allow_nan=False), min_size=20, max_size=400), st.sampled_from([0.05, 0.5, 0.95, 0.99]))
def test_histogram_quantile_within_half_a_bin_of_its_rank(xs, p):
    q = Quantiles(exact_values=8)  # past 8 values: the histogram
    q.add(xs)
    assert not q.exact and q.count == len(xs) and q.max == max(xs)
    truth = sorted(xs)[math.floor(p * (len(xs) - 1))]  # the value at the rank the histogram answers
    assert abs(q.quantile(p) / truth - 1) <= math.sqrt(BIN_RATIO) - 1 + 1e-12


def test_memory_is_bounded_and_the_documented_error_holds():
    rng = np.random.default_rng(7)
    x = rng.lognormal(0.0, 1.5, size=400_000)
    q = Quantiles()
    for c in np.array_split(x, 4000):
        q.add(c)
    assert q._bins.nbytes < 200_000 and q._buf.size == 0
    for p in (0.5, 0.95, 0.99):
        assert q.quantile(p) == pytest.approx(np.percentile(x, p * 100), rel=1e-3)
    assert Quantiles().summary(KEYS) == {"median": 0.0, "p95": 0.0, "max": 0.0}


def test_agreement_counts():
    a = Agreement()
    for e, d in [(True, True), (False, None), (True, False), (False, False)]:
        a.add(e, d)
    assert (a.agree, a.total, a.value) == (2, 3, 0.6667) and Agreement().value is None


def _own_file(tmp_path, name, n, extra_lines=()):
    frames = rec(name).frames
    span = frames[-1].timestamp - frames[0].timestamp + 0.01
    path = tmp_path / f"{name}-{n}.jsonl"
    with RecordingWriter(path, metadata={"what": "looped"}) as w:
        for i in range(n):
            lap, k = divmod(i, len(frames))
            w.write(Frame(timestamp=frames[k].timestamp + lap * span, frame_id=i, hands=frames[k].hands))
    with open(path, "a") as f:
        for line in extra_lines:
            f.write(line + "\n")
    return path


def test_streamed_own_format_reads_as_the_whole_file_reader(tmp_path):
    path = _own_file(tmp_path, "flapping.json.lz", 400, extra_lines=['{"t": 1e9, "hands": [{"side": "up"}]}', "{trunc"])
    whole = read_recording(path)
    streamed = open_recording(path)
    assert isinstance(streamed, StreamedRecording) and isinstance(open_recording(recording("grab.json.lz")), Recording)
    got = list(streamed)
    assert len(got) == whole.valid == 400 and all(frames_equal(a, b) for a, b in zip(got, whole.frames))
    for key in ("read", "valid", "dropped", "dropped_hands", "fps", "duration_s", "metadata", "layout"):
        assert getattr(streamed, key) == getattr(whole, key), key
    assert streamed.dropped == {"malformed": 2} and streamed.read == 402
    assert len(list(streamed)) == 400  # read again


def test_streamed_file_without_a_valid_frame_is_one_clear_error(tmp_path):
    path = _own_file(tmp_path, "pinch.json.lz", 0, extra_lines=["{trunc"])
    with pytest.raises(InputError, match="no valid frames among 1 read"):
        list(open_recording(path))


@pytest.mark.slow  # writes and streams a long recording
def test_streaming_holds_one_line_at_a_time(tmp_path):
    """Reading 3,000 frames as a stream peaks far below holding them (tracemalloc; measured ~0.05 vs ~13 MB)."""
    path = _own_file(tmp_path, "grab.json.lz", 3000)
    tracemalloc.start()
    n = sum(1 for _ in open_recording(path))
    streamed = tracemalloc.get_traced_memory()[1]
    tracemalloc.reset_peak()
    whole = read_recording(path)
    held = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert n == whole.valid == 3000 and streamed < 1 << 20 and held > 5 * streamed, (streamed, held)


@pytest.mark.parametrize("name", ["flapping.json.lz", "pinch-57fps.json.lz"])
def test_calibration_sample_is_calibrate_when_it_holds_every_hand(name):
    frames = rec(name).frames
    sample = CalibrationSample()
    for f in frames:
        sample.add(f)
    fitted = sample.fit(default_hand)
    for key, hands in group_hands(frames).items():
        exact, _ = calibrate(hands, default_hand(key[0]), name=f"{key[0]}-{key[1]}", source=f"hand id {key[1]}")
        assert fitted[key].to_dict() == exact.to_dict()


def test_calibration_sample_is_bounded_and_seeded():
    frames = rec("grab.json.lz").frames
    runs = []
    for _ in range(2):
        sample = CalibrationSample(capacity=64)
        for f in frames * 3:
            sample.add(f)
        assert sample.counts == {("right", 12): 3 * len(frames)} and len(sample._J[("right", 12)]) == 64
        runs.append(sample.fit(default_hand)[("right", 12)])
    exact, _ = calibrate(group_hands(frames)[("right", 12)], default_hand("right"))
    assert runs[0].to_dict() == runs[1].to_dict()
    assert runs[0].thumb_metacarpal == pytest.approx(exact.thumb_metacarpal, abs=1e-6)
