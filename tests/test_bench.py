"""The benchmark package: above the library, every benchmark imported up front (a broken one fails)."""
from __future__ import annotations

import importlib
import pkgutil

import grimp
import pytest

import vgrasp.bench as bench
from vgrasp.bench.filters import bench_filters
from vgrasp.bench.rules import bench_rules


def test_every_part_is_a_benchmark_function():
    names = [name for name, _, _ in bench.PARTS]
    assert len(set(names)) == len(names)
    for _, func, renames in bench.PARTS:
        assert callable(func) and func.__module__.startswith("vgrasp.bench.")
        assert all(isinstance(k, str) and isinstance(v, str) for k, v in renames.items())


@pytest.mark.parametrize("name", sorted(m.name for m in pkgutil.iter_modules(bench.__path__)))
def test_every_bench_module_imports(name):
    """An import error is a failure here (the old registry skipped a part whose import failed)."""
    importlib.import_module(f"vgrasp.bench.{name}")


def test_nothing_in_the_library_imports_the_benchmarks():
    graph = grimp.build_graph("vgrasp", cache_dir=None)
    importers = {m for m in graph.find_modules_that_directly_import("vgrasp.bench")}
    for m in graph.find_children("vgrasp.bench"):
        importers |= graph.find_modules_that_directly_import(m)
    outside = {m for m in importers if not m.startswith(("vgrasp.bench", "vgrasp.cli"))}
    assert not outside, outside


def test_bench_rules_returns_the_key():
    out = bench_rules(n=200, repeats=1)
    assert out["rules_us"] > 0 and out["rules_numpy_us"] > 0 and "aggregate_us" in out


@pytest.mark.slow
def test_bench_filters_measures_against_parsing():
    out = bench_filters(repeats=1)
    assert set(out) == {"filter_us", "one_euro_us", "parse_us", "ratio"}
    assert out["ratio"] == pytest.approx(out["filter_us"] / out["parse_us"])


@pytest.mark.slow  # a served session
def test_bench_view_times_the_feed_in_a_served_session():
    from vgrasp.bench.view import bench_view

    out = bench_view()
    assert out["view_us"] > 0 and out["view_frames"] > 100
    assert out["view_nodes"] == 1 + 1 + 5 + 16  # ground, table, the 5 objects, the hand's palm and 15 bones


@pytest.mark.slow
def test_bench_frame_times_the_physics_of_the_pipelines_own_world():
    """The baseline world runs the engine outside the clock (it must reproduce the pipeline's events, or the
    benchmark fails); the keys keep their meaning: ratio = frame_us / raw_step_us."""
    from vgrasp.bench.frame import bench_frame

    out = bench_frame()
    assert {"frame_us", "raw_step_us", "raw_step_no_engine_us", "ratio", "realtime_factor", "python_us"} <= set(out)
    assert out["ratio"] == pytest.approx(out["frame_us"] / out["raw_step_us"], rel=1e-3)
    assert out["python_us"] == pytest.approx(out["frame_us"] - out["raw_step_us"], abs=0.02)
    assert out["raw_step_us"] > 0 and out["raw_step_no_engine_us"] > 0 and out["accelerated"] is False
