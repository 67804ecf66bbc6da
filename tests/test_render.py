"""Tests of usr_gym.envs.render: frames of the robot on its path, pure numpy."""

from __future__ import annotations

import importlib.util
import math
import time
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

import usr_gym


def _load_render() -> ModuleType:
    try:
        from usr_gym.envs import render

        return render
    except ImportError:  # usr_gym.envs needs gymnasium; render.py alone is pure numpy: load it
        path = Path(usr_gym.__file__).parent / "envs" / "render.py"
        spec = importlib.util.spec_from_file_location("usr_gym_envs_render", path)
        assert spec is not None and spec.loader is not None
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        return mod


R = _load_render()
L = 0.14  # link half-length, m


def straight_robot(n: int = 10, x0: float = 0.0, y0: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Link centres of a straight robot along +x, the head (last) at the largest x."""
    return x0 + 2 * L * np.arange(n), np.full(n, y0)


def kwargs(**over: object) -> dict:
    lx, ly = straight_robot()
    base = dict(
        path_x=np.linspace(-5.0, 30.0, 200),
        path_y=np.full(200, -1.0),
        link_x=lx,
        link_y=ly,
        head_angle=0.0,
    )
    base.update(over)
    return base


def pixel_of(x: float, y: float, extent: tuple[float, float, float, float], w: int, h: int):
    """(row, col) of world point (x, y) for a square extent that fills the frame."""
    xmin, xmax, ymin, ymax = extent
    s = min(w / (xmax - xmin), h / (ymax - ymin))
    cx, cy = 0.5 * (xmin + xmax), 0.5 * (ymin + ymax)
    left, top = cx - 0.5 * w / s, cy + 0.5 * h / s
    return math.floor((top - y) * s), math.floor((x - left) * s)


EXT = (-2.0, 6.0, -4.0, 4.0)


def test_shape_dtype_and_size():
    f = R.render_frame(**kwargs())
    assert f.shape == (480, 480, 3) and f.dtype == np.uint8
    g = R.render_frame(**kwargs(width=320, height=200))
    assert g.shape == (200, 320, 3) and g.dtype == np.uint8
    assert f.flags.writeable and f.flags.c_contiguous


def test_frame_is_not_blank():
    f = R.render_frame(**kwargs())
    packed = f.reshape(-1, 3).astype(np.int64) @ np.array([65536, 256, 1])
    colours = np.unique(packed)
    assert len(colours) > 20
    assert f.std() > 5
    # the path colour, body colour and head colour all appear
    for c in (R.PATH_COLOR, R.BODY_COLOR, R.HEAD_COLOR):
        assert np.all(f == np.array(c, np.uint8), axis=-1).sum() > 10, c


def test_robot_pixels_where_the_robot_is():
    lx, ly = straight_robot()
    f = R.render_frame(**kwargs(extent=EXT))
    for j in range(len(lx)):
        r, c = pixel_of(lx[j], ly[j], EXT, 480, 480)
        want = R.HEAD_COLOR if j == len(lx) - 1 else R.BODY_COLOR
        assert tuple(f[r, c]) == want, (j, tuple(f[r, c]))
    # and not far off the robot (1 m above it): background-ish, no robot colours
    r, c = pixel_of(lx[3], ly[3] + 1.0, EXT, 480, 480)
    assert tuple(f[r, c]) not in (R.BODY_COLOR, R.HEAD_COLOR)


def test_follow_mode_centres_the_robot():
    lx, ly = straight_robot(x0=100.0, y0=-50.0)
    f = R.render_frame(**kwargs(link_x=lx, link_y=ly))
    # extent=None: 12 m wide window centred on the links' mean -> the middle link is mid-frame
    mask = np.all(f == np.array(R.BODY_COLOR, np.uint8), axis=-1)
    rows, cols = np.nonzero(mask)
    assert abs(rows.mean() - 240) < 6 and abs(cols.mean() - 240) < 30


def test_frame_changes_when_the_robot_moves():
    a = R.render_frame(**kwargs(extent=EXT))
    lx, ly = straight_robot(y0=1.0)
    b = R.render_frame(**kwargs(extent=EXT, link_x=lx, link_y=ly))
    assert not np.array_equal(a, b)
    r, c = pixel_of(lx[4], 1.0, EXT, 480, 480)
    assert tuple(b[r, c]) == R.BODY_COLOR and tuple(a[r, c]) != R.BODY_COLOR


def test_deterministic_and_independent_of_previous_frames():
    a = R.render_frame(**kwargs(text=["t = 1.0 s"]))
    a[:] = 0  # scribbling on a returned frame must not leak into later frames
    b = R.render_frame(**kwargs(text=["t = 1.0 s"]))
    c = R.render_frame(**kwargs(text=["t = 1.0 s"]))
    assert np.array_equal(b, c) and b.any()


def test_view_cone_is_drawn_along_head_angle():
    lx, ly = straight_robot()
    up = math.pi / 2
    with_cone = R.render_frame(**kwargs(extent=EXT, head_angle=up, view_range=3.0))
    no_cone = R.render_frame(**kwargs(extent=EXT, head_angle=up, view_range=0.0))
    r, c = pixel_of(lx[-1] + 0.1, ly[-1] + 2.0, EXT, 480, 480)  # 2 m ahead (along +y)
    assert with_cone[r, c].astype(int).sum() > no_cone[r, c].astype(int).sum() + 30
    r, c = pixel_of(lx[-1], ly[-1] - 2.0, EXT, 480, 480)  # behind the head: no cone
    assert np.array_equal(with_cone[r, c], no_cone[r, c])
    r, c = pixel_of(lx[-1], ly[-1] + 3.5, EXT, 480, 480)  # beyond view_range: no cone
    assert np.array_equal(with_cone[r, c], no_cone[r, c])


def test_trail_targets_and_text_are_drawn():
    base = R.render_frame(**kwargs(extent=EXT))
    trail = R.render_frame(
        **kwargs(extent=EXT, trail_x=np.array([-1.0, -1.0]), trail_y=np.array([-3.0, 3.0]))
    )
    r, c = pixel_of(-1.0, 2.0, EXT, 480, 480)
    assert tuple(trail[r, c]) == R.TRAIL_COLOR and tuple(base[r, c]) != R.TRAIL_COLOR
    tg = R.render_frame(**kwargs(extent=EXT, targets=[(4.0, 2.5, 0.5)]))
    r, c = pixel_of(4.0, 2.5, EXT, 480, 480)
    assert tg[r, c, 1] > base[r, c, 1] + 40  # greener
    r, c = pixel_of(4.0 + 0.49, 2.5, EXT, 480, 480)  # on the ring
    assert tuple(tg[r, c]) == R.TARGET_COLOR
    txt = R.render_frame(**kwargs(extent=EXT, text=["hello 123"]))
    assert not np.array_equal(txt[:40, :200], base[:40, :200])
    assert np.all(txt[:40, :200] == np.array(R.TEXT_COLOR, np.uint8), axis=-1).sum() > 50
    assert np.array_equal(R.render_frame(**kwargs(text="a")), R.render_frame(**kwargs(text=["a"])))


def test_link_angles_argument_is_used():
    lx, ly = straight_robot()
    f = R.render_frame(**kwargs(extent=EXT, link_angles=np.full(len(lx), math.pi / 2)))
    r, c = pixel_of(lx[4], ly[4] + 0.8 * L, EXT, 480, 480)  # links drawn vertically
    assert tuple(f[r, c]) == R.BODY_COLOR
    g = R.render_frame(**kwargs(extent=EXT))
    assert tuple(g[r, c]) != R.BODY_COLOR


def test_single_link_and_single_path_point():
    f = R.render_frame(path_x=[0.0], path_y=[0.0], link_x=[1.0], link_y=[1.0], head_angle=0.3)
    assert f.shape == (480, 480, 3)
    assert np.all(f == np.array(R.HEAD_COLOR, np.uint8), axis=-1).any()


def test_real_robot_from_the_simulator():
    sim = usr_gym.BatchSimulator(None, 1)
    sim.step(3000)
    lx, ly = sim.link_positions()
    px, py = sim.path_points()
    st = sim.state()
    f = R.render_frame(
        path_x=px, path_y=py, link_x=lx[0], link_y=ly[0], head_angle=float(st["theta"][0])
    )
    assert np.all(f == np.array(R.HEAD_COLOR, np.uint8), axis=-1).sum() > 10
    assert np.all(f == np.array(R.BODY_COLOR, np.uint8), axis=-1).sum() > 50


def test_far_zoom_and_far_away_geometry_are_fine():
    # a path far outside a tiny window and a huge window both render quickly
    f = R.render_frame(**kwargs(extent=(0.0, 0.01, 0.0, 0.01)))
    assert f.shape == (480, 480, 3)
    g = R.render_frame(**kwargs(extent=(-1e4, 1e4, -1e4, 1e4)))
    assert g.shape == (480, 480, 3)
    # zoomed in on one link: links several hundred pixels wide, drawn as distance fields
    t0 = time.perf_counter()
    h = R.render_frame(**kwargs(extent=(1.0, 1.2, -0.1, 0.1)))
    assert time.perf_counter() - t0 < 1.0
    assert np.all(h == np.array(R.BODY_COLOR, np.uint8), axis=-1).mean() > 0.2


@pytest.mark.parametrize(
    "over, exc",
    [
        (dict(link_x=np.zeros(3)), ValueError),  # length mismatch with link_y
        (dict(path_y=np.zeros(5)), ValueError),
        (dict(path_x=np.array([]), path_y=np.array([])), ValueError),
        (dict(link_x=np.array([]), link_y=np.array([])), ValueError),
        (dict(link_x=np.zeros((2, 5)), link_y=np.zeros((2, 5))), ValueError),
        (dict(head_angle=math.nan), ValueError),
        (dict(view_half_angle=-0.1), ValueError),
        (dict(view_half_angle=4.0), ValueError),
        (dict(view_range=-1.0), ValueError),
        (dict(width=0), ValueError),
        (dict(height=100000), ValueError),
        (dict(width=480.0), TypeError),
        (dict(extent=(1.0, 0.0, 0.0, 1.0)), ValueError),
        (dict(extent=(0.0, 1.0, 0.0)), ValueError),
        (dict(extent=(0.0, math.inf, 0.0, 1.0)), ValueError),
        (dict(trail_x=np.zeros(3)), ValueError),  # trail_y missing
        (dict(trail_x=np.zeros(3), trail_y=np.zeros(4)), ValueError),
        (dict(targets=np.zeros((2, 4))), ValueError),
        (dict(targets=[(0.0, 0.0, -1.0)]), ValueError),
        (dict(link_angles=np.zeros(3)), ValueError),
        (dict(link_half_length=0.0), ValueError),
        (dict(text=[1, 2]), TypeError),
        (dict(head_angle="north"), TypeError),
    ],
)
def test_bad_inputs_raise(over, exc):
    with pytest.raises(exc):
        R.render_frame(**kwargs(**over))


def test_nan_positions_raise():
    lx = straight_robot()[0].copy()
    lx[3] = np.nan
    with pytest.raises(ValueError, match="link_x"):
        R.render_frame(**kwargs(link_x=lx))
    with pytest.raises(ValueError, match="path_y"):
        R.render_frame(**kwargs(path_y=np.full(200, np.inf)))


def test_render_grid():
    a = np.zeros((10, 20, 3), np.uint8)
    frames = [a + i for i in range(5)]
    g = R.render_grid(frames, 2)
    assert g.shape == (30, 40, 3) and g.dtype == np.uint8
    assert g[0, 0, 0] == 0 and g[0, 20, 0] == 1 and g[10, 0, 0] == 2 and g[20, 0, 0] == 4
    assert np.all(g[20:, 20:] == 0)  # missing cell: black
    assert R.render_grid(frames, 10).shape == (10, 100, 3)  # cols capped at len(frames)
    assert R.render_grid(np.stack(frames), 5).shape == (10, 100, 3)
    with pytest.raises(ValueError):
        R.render_grid([], 2)
    with pytest.raises(ValueError):
        R.render_grid(frames, 0)
    with pytest.raises(ValueError):
        R.render_grid([a, np.zeros((10, 21, 3), np.uint8)], 2)
    with pytest.raises(ValueError):
        R.render_grid([a.astype(np.float32)], 1)


def test_render_is_fast():
    sim = usr_gym.BatchSimulator(None, 1)
    sim.step(2000)
    lx, ly = sim.link_positions()
    px, py = sim.path_points()
    kw = dict(
        path_x=px,
        path_y=py,
        link_x=lx[0],
        link_y=ly[0],
        head_angle=0.1,
        trail_x=np.linspace(-1, 1, 240),
        trail_y=np.zeros(240),
        targets=[(2.0, 1.0)],
        text=["t = 2.0 s", "e_s = 0.01 m"],
    )
    R.render_frame(**kw)
    times = []
    for _ in range(15):
        t0 = time.perf_counter()
        R.render_frame(**kw)
        times.append(time.perf_counter() - t0)
    # ~1-3 ms on one core; the bound is loose because the test machine is shared
    assert float(np.median(times)) < 0.025
