"""Stereo rendering: eye geometry, disparity f·IPD/z (projected and in rendered pixels), FOV option."""
from dataclasses import replace

import numpy as np
import pybullet
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vgrasp.render import stereo
from vgrasp.render.snapshot import Camera
from vgrasp.render.stereo import (
    StereoConfig,
    anaglyph,
    camera_axes,
    depth,
    expected_disparity_px,
    eye_cameras,
    render_camera,
    render_stereo,
    select_renderer,
    side_by_side,
    zero_parallax_shift_px,
)

SMALL = StereoConfig(width=96, height=72, renderer="tiny")
HEAD = Camera(eye=(0.0, -0.5, 0.3), target=(0.0, 0.0, 0.3), fov_deg=40.0)


def _red_ball(sim, position, radius=0.02):
    c = sim.client
    vis = c.createVisualShape(pybullet.GEOM_SPHERE, radius=radius, rgbaColor=[1, 0, 0, 1])
    return c.createMultiBody(0, -1, vis, basePosition=list(position))


def _red_centroid(img):
    r, g, b = (img[..., i].astype(int) for i in range(3))
    mask = (r > 120) & (g < 80) & (b < 80)
    assert mask.sum() > 10, "the red ball is not in the picture"
    ys, xs = np.nonzero(mask)
    return xs.mean(), ys.mean()


def test_eye_cameras_are_parallel_ipd_apart_with_same_intrinsics():
    cfg = StereoConfig(ipd_m=0.07, width=200, height=100, fov_deg=50)
    left, right = eye_cameras(HEAD, cfg)
    assert np.linalg.norm(np.subtract(right.eye, left.eye)) == pytest.approx(0.07)
    f_l, r_l, _ = camera_axes(left)
    f_r, _, _ = camera_axes(right)
    assert np.allclose(f_l, f_r) and np.allclose(f_l, camera_axes(HEAD)[0])  # parallel axes, no toe-in
    assert np.dot(np.subtract(right.eye, left.eye), r_l) == pytest.approx(0.07)  # along the right vector
    for cam in (left, right):
        assert (cam.width, cam.height, cam.fov_deg) == (200, 100, 50)
    assert np.allclose(np.add(left.eye, right.eye) / 2, HEAD.eye)


@pytest.fixture(scope="module")
def msim():
    from vgrasp.sim.world import Sim

    with Sim() as s:
        yield s


@settings(max_examples=40, deadline=None)
@given(x=st.floats(-0.1, 0.1), y=st.floats(-0.2, 0.6), z=st.floats(0.2, 0.4),
       ipd=st.floats(0.04, 0.08), fov=st.floats(20, 90))
def test_projected_disparity_is_f_ipd_over_z(msim, x, y, z, ipd, fov):
    sim = msim  # projection only: nothing is added to this world
    cfg = StereoConfig(ipd_m=ipd, width=320, height=240, fov_deg=fov)
    left, right = eye_cameras(HEAD, cfg)
    p = np.array([[x, y, z]])
    pl, pr = left.project(sim.client, p)[0], right.project(sim.client, p)[0]
    assert pl[1] == pytest.approx(pr[1], abs=1e-6)  # no vertical disparity
    assert pl[0] - pr[0] == pytest.approx(expected_disparity_px(left, p, ipd)[0], rel=1e-6)
    assert depth(left, p)[0] == pytest.approx(y + 0.5)


def test_rendered_disparity_matches_f_ipd_over_z(sim):
    cfg = replace(SMALL, width=160, height=120)
    near = (0.0, -0.2, 0.3)  # 0.3 m in front of the head
    _red_ball(sim, near)
    frame = render_stereo(sim, HEAD, cfg)
    assert frame.left.shape == frame.right.shape == (120, 160, 3)
    (xl, yl), (xr, yr) = _red_centroid(frame.left), _red_centroid(frame.right)
    want = expected_disparity_px(frame.left_camera, [near], cfg.ipd_m)[0]  # f·IPD/z = 144.2·0.063/0.3 ≈ 30 px
    assert want > 20
    assert xl - xr == pytest.approx(want, abs=1.5)
    assert yl == pytest.approx(yr, abs=0.5)


def test_disparity_shrinks_with_depth(sim):
    _red_ball(sim, (0.0, 0.3, 0.3), radius=0.04)  # 0.8 m away
    frame = render_stereo(sim, HEAD, replace(SMALL, width=160, height=120))
    d = _red_centroid(frame.left)[0] - _red_centroid(frame.right)[0]
    want = expected_disparity_px(frame.left_camera, [(0.0, 0.3, 0.3)], 0.063)[0]  # ≈ 11 px
    assert d == pytest.approx(want, abs=1.5)


def test_stereo_shapes_and_side_by_side(sim):
    sim.add_ground()
    _red_ball(sim, (0.0, 0.0, 0.3))
    f = render_stereo(sim, HEAD, SMALL)
    assert f.left.shape == (72, 96, 3) and f.left.dtype == np.uint8
    sbs = f.side_by_side()
    assert sbs.shape == (72, 192, 3)
    assert np.array_equal(sbs[:, :96], f.left) and np.array_equal(sbs[:, 96:], f.right)
    assert side_by_side(f.left, f.right, gap_px=4).shape == (72, 196, 3)
    assert not np.array_equal(f.left, f.right)  # the eyes see different pictures
    an = anaglyph(f.left, f.right)
    assert np.array_equal(an[..., 0], f.left[..., 0]) and np.array_equal(an[..., 1:], f.right[..., 1:])
    sh = anaglyph(f.left, f.right, shift_px=10)
    assert sh.shape == (72, 86, 3) and np.array_equal(sh[..., 0], f.left[:, 10:, 0])
    assert zero_parallax_shift_px(f.left_camera, 0.5, 0.063) == round(stereo.focal_px(f.left_camera) * 0.063 / 0.5)
    with pytest.raises(ValueError, match="same"):
        side_by_side(f.left, f.right[:, :50])


def test_reduced_fov_with_pixel_density_is_a_centre_crop(sim):
    sim.add_ground()
    _red_ball(sim, (0.0, 0.0, 0.3), radius=0.05)
    full = StereoConfig(width=160, height=120, fov_deg=40, renderer="tiny")
    red = replace(full, reduced_fov_deg=20)
    w, h = red.eye_size
    k = np.tan(np.radians(10)) / np.tan(np.radians(20))  # ≈ 0.484: fewer pixels, same density
    assert (w, h) == (round(160 * k), round(120 * k)) == (78, 58)
    a = render_stereo(sim, HEAD, full).left
    b = render_stereo(sim, HEAD, red).left
    assert b.shape == (h, w, 3)
    y0, x0 = (120 - h) // 2, (160 - w) // 2
    crop = a[y0:y0 + h, x0:x0 + w].astype(int)
    assert np.mean(np.abs(crop - b.astype(int))) < 12  # the same view at the same pixel density
    other = a[:h, :w].astype(int)  # a wrong crop differs much more
    assert np.mean(np.abs(other - b.astype(int))) > np.mean(np.abs(crop - b.astype(int))) + 5


def test_reduced_fov_keep_size_magnifies(sim):
    sim.add_ground()
    _red_ball(sim, (0.0, 0.0, 0.3), radius=0.03)
    full = StereoConfig(width=96, height=72, renderer="tiny")
    mag = replace(full, reduced_fov_deg=20, keep_pixel_density=False)
    a, b = render_stereo(sim, HEAD, full).left, render_stereo(sim, HEAD, mag).left
    assert a.shape == b.shape and not np.array_equal(a, b)
    red = lambda img: ((img[..., 0] > 120) & (img[..., 1] < 80)).sum()
    assert red(b) > 3 * red(a)  # half the FOV: the ball covers ~4× the pixels


def test_config_validation_quotes_the_value(tmp_path):
    with pytest.raises(ValueError, match="ipd_m .* got 5"):
        StereoConfig(ipd_m=5)
    with pytest.raises(ValueError, match="reduced_fov_deg .* got 50"):
        StereoConfig(fov_deg=40, reduced_fov_deg=50)
    with pytest.raises(ValueError, match="renderer"):
        StereoConfig(renderer="vulkan")
    with pytest.raises(ValueError, match="width"):
        StereoConfig(width=4)
    p = tmp_path / "s.toml"
    p.write_text("[stereo]\nipd_m = 0.065\nreduced_fov_deg = 30.0\n")
    cfg = StereoConfig.from_toml(p)
    assert cfg.ipd_m == 0.065 and cfg.eye_fov_deg == 30.0
    with pytest.raises(ValueError, match="unknown"):
        StereoConfig.from_dict({"ipd": 1})


def test_renderer_falls_back_to_tiny(sim, monkeypatch):
    assert select_renderer(sim, "tiny").name == "tiny"
    monkeypatch.setattr(stereo, "gpu_present", lambda: False)
    from vgrasp.sim.world import Sim

    with Sim() as s2:
        r = select_renderer(s2, "auto")
        assert r.name == "tiny" and "no GPU" in r.reason
    monkeypatch.setattr(stereo, "gpu_present", lambda: True)
    import pkgutil

    monkeypatch.setattr(pkgutil, "get_loader", lambda name: None)
    with Sim() as s3:
        r = select_renderer(s3, "opengl")
        assert r.name == "tiny" and "not installed" in r.reason
        assert render_camera(s3, replace(HEAD, width=32, height=24), SMALL).shape == (24, 32, 3)
