"""Top-down RGB frames of an underwater snake robot following a path, in pure numpy.

:func:`render_frame` draws one frame: a water-coloured background with a metric grid, the desired
path, an optional trail (the robot's past positions) and circular targets, the head's view cone,
the robot's links (the head, the last link, in a distinct colour) and optional text lines in a
built-in 5x8 bitmap font. :func:`render_grid` tiles frames of one shape.

Coordinates are world metres, x to the right and y up; the scale is uniform (one pixel is the same
length in x and y). No anti-aliasing; a 480x480 frame takes 2-3 ms on one core.

Example::

    frame = render_frame(path_x=px, path_y=py, link_x=lx, link_y=ly, head_angle=theta_head,
                         text=["t = 12.5 s"])          # (480, 480, 3) uint8
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from functools import lru_cache
from typing import Any

import numpy as np
import numpy.typing as npt

__all__ = [
    "BODY_COLOR",
    "CONE_COLOR",
    "HEAD_COLOR",
    "PATH_COLOR",
    "TARGET_COLOR",
    "TRAIL_COLOR",
    "WATER_COLOR",
    "render_frame",
    "render_grid",
]

# Colours (RGB, uint8-valued). Tests and users may look pixels up by these.
WATER_COLOR = (18, 72, 112)  # background at the top; the bottom is slightly darker
GRID_COLOR = (40, 98, 138)
GRID_MAJOR_COLOR = (62, 122, 160)
PATH_COLOR = (236, 236, 220)
TRAIL_COLOR = (120, 220, 235)
BODY_COLOR = (250, 160, 40)
HEAD_COLOR = (230, 40, 50)
OUTLINE_COLOR = (20, 24, 30)
JOINT_COLOR = (70, 40, 10)
CONE_COLOR = (255, 240, 140)
TARGET_COLOR = (90, 230, 110)
TEXT_COLOR = (255, 255, 255)

FOLLOW_WIDTH_M = 12.0
"""Width of the window, m, when ``extent=None`` (the window follows the robot)."""

_CONE_ALPHA = 0.28
_TARGET_ALPHA = 0.45
_DEFAULT_TARGET_RADIUS_M = 0.25
_TEXT_BOX_ALPHA = 0.55


# --------------------------------------------------------------------------------------------
# public API


def render_frame(
    *,
    path_x: npt.ArrayLike,
    path_y: npt.ArrayLike,
    link_x: npt.ArrayLike,
    link_y: npt.ArrayLike,
    head_angle: float,
    view_half_angle: float = 0.35,
    view_range: float = 3.0,
    trail_x: npt.ArrayLike | None = None,
    trail_y: npt.ArrayLike | None = None,
    targets: npt.ArrayLike | None = None,
    text: str | Sequence[str] = (),
    width: int = 480,
    height: int = 480,
    extent: Sequence[float] | None = None,
    link_angles: npt.ArrayLike | None = None,
    link_half_length: float | None = None,
) -> np.ndarray:
    """Draw one top-down frame and return it as a ``(height, width, 3)`` uint8 array.

    Args:
        path_x, path_y: desired path sample points, m (1-D, same length >= 1), drawn as a polyline.
        link_x, link_y: the robot's N link centres, m, the head last (1-D, same length >= 1).
        head_angle: direction of the view cone, rad (world frame, counter-clockwise from +x).
        view_half_angle: half-angle of the view cone, rad, in [0, pi].
        view_range: radius of the view cone, m (>= 0; 0 draws no cone). The cone's apex is the
            head link's centre.
        trail_x, trail_y: optional past positions, m (1-D, same length), drawn as a thin polyline.
        targets: optional circles, an array of shape (K, 2) ``(x, y)`` (radius 0.25 m) or (K, 3)
            ``(x, y, radius)``, m.
        text: lines of text drawn at the top left (a single str is one line). Characters outside
            the built-in font (printable ASCII and the degree sign) are drawn as boxes.
        width, height: frame size, pixels, each in [16, 8192].
        extent: ``(xmin, xmax, ymin, ymax)`` in m, fitted into the frame at a uniform scale and
            centred; ``None`` follows the robot with a window 12 m wide centred on its links.
        link_angles: optional link angles, rad (length N). By default each link's direction is
            estimated from neighbouring link centres (exact for a straight robot, within a few
            degrees for the gait's joint angles); the head link's direction is ``head_angle``
            when N = 1.
        link_half_length: half-length l of a link, m (each link is 2l long). By default half the
            largest distance between consecutive centres (0.14 m for a single link).

    Raises:
        ValueError: on arrays of the wrong shape or length, non-finite numbers, or out-of-range
            scalars. TypeError: on non-numeric input.
    """
    w = _check_int("width", width, 16, 8192)
    h = _check_int("height", height, 16, 8192)
    px = _check_1d("path_x", path_x)
    py = _check_1d("path_y", path_y, len(px), "path_x")
    lx = _check_1d("link_x", link_x)
    ly = _check_1d("link_y", link_y, len(lx), "link_x")
    if len(px) < 1:
        raise ValueError("path_x must have at least one point")
    if len(lx) < 1:
        raise ValueError("link_x must have at least one link centre")
    head = _check_scalar("head_angle", head_angle)
    half = _check_scalar("view_half_angle", view_half_angle, 0.0, math.pi)
    vrange = _check_scalar("view_range", view_range, 0.0, 1e6)
    if (trail_x is None) != (trail_y is None):
        raise ValueError("trail_x and trail_y must be given together")
    tx = ty = None
    if trail_x is not None:
        tx = _check_1d("trail_x", trail_x)
        ty = _check_1d("trail_y", trail_y, len(tx), "trail_x")
    tg = _check_targets(targets)
    lines = _check_text(text)
    angles = None
    if link_angles is not None:
        angles = _check_1d("link_angles", link_angles, len(lx), "link_x")
    half_len = None
    if link_half_length is not None:
        half_len = _check_scalar("link_half_length", link_half_length, 0.0, 1e3)
        if half_len <= 0.0:
            raise ValueError(f"link_half_length must be > 0, got {link_half_length}")

    # world -> pixel transform: col = (x - left) * s, row = (top - y) * s
    if extent is None:
        s = w / FOLLOW_WIDTH_M
        cx, cy = float(lx.mean()), float(ly.mean())
    else:
        ext = _check_1d("extent", extent, 4, "(xmin, xmax, ymin, ymax)")
        xmin, xmax, ymin, ymax = (float(v) for v in ext)
        if not (xmin < xmax and ymin < ymax):
            raise ValueError(f"extent must satisfy xmin < xmax and ymin < ymax, got {tuple(ext)}")
        s = min(w / (xmax - xmin), h / (ymax - ymin))
        cx, cy = 0.5 * (xmin + xmax), 0.5 * (ymin + ymax)
    left, top = cx - 0.5 * w / s, cy + 0.5 * h / s

    def to_px(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return (x - left) * s, (top - y) * s

    img = _background(h, w).copy()
    _draw_grid(img, left, top, s)

    # path and trail
    path_w = max(2.0, w / 240)
    _draw_polyline(img, *to_px(px, py), PATH_COLOR, path_w)
    if tx is not None and ty is not None and len(tx) >= 1:
        _draw_polyline(img, *to_px(tx, ty), TRAIL_COLOR, max(1.0, path_w - 1.0))

    # targets
    for x, y, r in tg:
        c, rr = to_px(np.array([x]), np.array([y]))
        _draw_disc(img, float(c[0]), float(rr[0]), r * s, TARGET_COLOR, _TARGET_ALPHA, ring=True)

    # robot geometry
    dirs = _link_angles(lx, ly, head) if angles is None else angles
    if half_len is None:
        if len(lx) >= 2:
            half_len = 0.5 * float(np.max(np.hypot(np.diff(lx), np.diff(ly))))
        else:
            half_len = 0.14
        half_len = max(half_len, 1e-3)
    ux, uy = np.cos(dirs) * half_len, np.sin(dirs) * half_len
    hx, hy = float(lx[-1]), float(ly[-1])

    # view cone (under the robot)
    if vrange > 0.0:
        apx, apy = to_px(np.array([hx]), np.array([hy]))
        _draw_cone(img, float(apx[0]), float(apy[0]), head, half, vrange * s)

    # links: dark outline, then body, then head, then joints
    link_w = max(3.0, 0.7 * half_len * s)
    x0, y0 = to_px(lx - ux, ly - uy)
    x1, y1 = to_px(lx + ux, ly + uy)
    _draw_segments(img, x0, y0, x1, y1, OUTLINE_COLOR, link_w + 2.0)
    _draw_segments(img, x0[:-1], y0[:-1], x1[:-1], y1[:-1], BODY_COLOR, link_w)
    _draw_segments(img, x0[-1:], y0[-1:], x1[-1:], y1[-1:], HEAD_COLOR, link_w + 1.0)
    if len(lx) >= 2:
        _stamp(img, x1[:-1], y1[:-1], max(0.5, 0.25 * link_w), JOINT_COLOR)

    # text
    scale = max(1, min(w, h) // 240)
    grid_step = _grid_step(w / s)
    label = f"grid {_fmt_len(grid_step)}"
    _draw_text_block(img, [label], 4 * scale, h - 4 * scale - 8 * scale, scale)
    if lines:
        _draw_text_block(img, lines, 4 * scale, 4 * scale, scale)
    return img


def render_grid(frames: Sequence[np.ndarray], cols: int) -> np.ndarray:
    """Tile ``frames`` (all of one shape ``(H, W, 3)`` uint8) row by row, ``cols`` per row.

    Missing cells of the last row are black. Returns ``(rows * H, cols' * W, 3)`` uint8 with
    ``cols' = min(cols, len(frames))``.
    """
    if isinstance(frames, np.ndarray) and frames.ndim == 4:
        frames = list(frames)
    if not isinstance(frames, Sequence) or isinstance(frames, str | bytes):
        raise TypeError(f"frames must be a sequence of arrays, got {type(frames).__name__}")
    n = len(frames)
    if n == 0:
        raise ValueError("frames must not be empty")
    c = min(_check_int("cols", cols, 1, 1 << 16), n)
    first = np.asarray(frames[0])
    if first.ndim != 3 or first.shape[2] != 3 or first.dtype != np.uint8:
        raise ValueError(
            f"frames[0] must be an (H, W, 3) uint8 array, got shape {first.shape} {first.dtype}"
        )
    fh, fw = first.shape[:2]
    rows = -(-n // c)
    out = np.zeros((rows * fh, c * fw, 3), dtype=np.uint8)
    for i, f in enumerate(frames):
        a = np.asarray(f)
        if a.shape != first.shape or a.dtype != np.uint8:
            raise ValueError(
                f"frames[{i}] has shape {a.shape} {a.dtype}, expected {first.shape} uint8"
            )
        r, k = divmod(i, c)
        out[r * fh : (r + 1) * fh, k * fw : (k + 1) * fw] = a
    return out


# --------------------------------------------------------------------------------------------
# validation


def _check_int(name: str, value: Any, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise TypeError(f"{name} must be an int in [{lo}, {hi}], got {type(value).__name__}")
    if not lo <= int(value) <= hi:
        raise ValueError(f"{name} must be an int in [{lo}, {hi}], got {value}")
    return int(value)


def _check_scalar(name: str, value: Any, lo: float = -math.inf, hi: float = math.inf) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        if isinstance(value, np.ndarray) and value.size == 1:
            value = value.item()
        else:
            raise TypeError(f"{name} must be a number, got {type(value).__name__}")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {v}")
    if not lo <= v <= hi:
        raise ValueError(f"{name} must be in [{lo:g}, {hi:g}], got {v}")
    return v


def _check_1d(name: str, value: Any, length: int | None = None, like: str = "") -> np.ndarray:
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise TypeError(f"{name} must be a 1-D array of numbers ({e})") from None
    if a.ndim != 1:
        raise ValueError(f"{name} must be 1-D, got shape {a.shape}")
    if length is not None and len(a) != length:
        raise ValueError(f"{name} must have the length of {like} ({length}), got {len(a)}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite")
    return a


def _check_targets(targets: Any) -> list[tuple[float, float, float]]:
    if targets is None:
        return []
    a = np.asarray(targets, dtype=np.float64)
    if a.size == 0:
        return []
    if a.ndim == 1 and a.shape[0] in (2, 3):
        a = a[None, :]
    if a.ndim != 2 or a.shape[1] not in (2, 3):
        raise ValueError(f"targets must have shape (K, 2) or (K, 3), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError("targets must be finite")
    if a.shape[1] == 2:
        a = np.column_stack([a, np.full(len(a), _DEFAULT_TARGET_RADIUS_M)])
    if np.any(a[:, 2] <= 0):
        raise ValueError("target radii must be > 0")
    return [(float(x), float(y), float(r)) for x, y, r in a]


def _check_text(text: Any) -> list[str]:
    if isinstance(text, str):
        return text.splitlines() or [""]
    if not isinstance(text, Iterable):
        raise TypeError(f"text must be a str or a sequence of str, got {type(text).__name__}")
    lines = list(text)
    for i, line in enumerate(lines):
        if not isinstance(line, str):
            raise TypeError(f"text[{i}] must be a str, got {type(line).__name__}")
    return lines


# --------------------------------------------------------------------------------------------
# geometry


def _link_angles(lx: np.ndarray, ly: np.ndarray, head_angle: float) -> np.ndarray:
    """Estimated link directions: the chord through each link's neighbours' centres."""
    n = len(lx)
    if n == 1:
        return np.array([head_angle])
    # centred differences inside, one-sided at the ends (the chord c[j+1]-c[j] bisects links j, j+1)
    dx = np.empty(n)
    dy = np.empty(n)
    dx[1:-1] = lx[2:] - lx[:-2]
    dy[1:-1] = ly[2:] - ly[:-2]
    dx[0], dy[0] = lx[1] - lx[0], ly[1] - ly[0]
    dx[-1], dy[-1] = lx[-1] - lx[-2], ly[-1] - ly[-2]
    return np.arctan2(dy, dx)


def _grid_step(span_m: float) -> float:
    """A 1-2-5 grid step giving between about 5 and 12 lines across ``span_m``."""
    raw = span_m / 12.0
    mag = 10.0 ** math.floor(math.log10(raw))
    for m in (1.0, 2.0, 5.0, 10.0):
        if m * mag >= raw:
            return m * mag
    return 10.0 * mag  # pragma: no cover


def _fmt_len(step: float) -> str:
    if step >= 1000:
        return f"{step / 1000:g} km"
    if step >= 1:
        return f"{step:g} m"
    if step >= 0.01:
        return f"{step * 100:g} cm"
    return f"{step * 1000:g} mm"


# --------------------------------------------------------------------------------------------
# raster primitives (img is (H, W, 3) uint8, coordinates are float pixels: col, row)


@lru_cache(maxsize=8)
def _background(h: int, w: int) -> np.ndarray:
    top = np.array(WATER_COLOR, dtype=np.float64)
    shade = np.linspace(1.0, 0.78, h)[:, None] * top[None, :]
    img = np.empty((h, w, 3), dtype=np.uint8)
    img[:] = shade.astype(np.uint8)[:, None, :]
    img.setflags(write=False)
    return img


def _draw_grid(img: np.ndarray, left: float, top: float, s: float) -> None:
    h, w = img.shape[:2]
    step = _grid_step(w / s)
    for horizontal in (False, True):
        lo = (top - h / s) if horizontal else left
        hi = top if horizontal else left + w / s
        k0, k1 = math.ceil(lo / step), math.floor(hi / step)
        ks = np.arange(k0, k1 + 1)
        vals = ks * step
        pix = np.floor((top - vals) * s if horizontal else (vals - left) * s).astype(np.int64)
        ok = (pix >= 0) & (pix < (h if horizontal else w))
        major = (ks % 5 == 0) & ok
        minor = ok & ~major
        if horizontal:
            img[pix[minor], :] = GRID_COLOR
            img[pix[major], :] = GRID_MAJOR_COLOR
        else:
            img[:, pix[minor]] = GRID_COLOR
            img[:, pix[major]] = GRID_MAJOR_COLOR


@lru_cache(maxsize=64)
def _disc_offsets(radius_q: int) -> tuple[np.ndarray, np.ndarray]:
    """Integer offsets (dr, dc) of a disc of radius ``radius_q / 4`` pixels (at least one)."""
    r = max(radius_q / 4.0, 0.5)
    k = math.ceil(r)
    dr, dc = np.mgrid[-k : k + 1, -k : k + 1]
    m = (dr**2 + dc**2) <= r * r + 1e-9
    if not m.any():  # pragma: no cover
        m[k, k] = True
    return dr[m].astype(np.int64), dc[m].astype(np.int64)


def _stamp(
    img: np.ndarray,
    cols: np.ndarray,
    rows: np.ndarray,
    radius: float,
    color: tuple[int, int, int],
    alpha: float | None = None,
) -> None:
    """Paint discs of ``radius`` pixels centred at (cols, rows)."""
    if len(cols) == 0:
        return
    h, w = img.shape[:2]
    if radius > _FAT_RADIUS and alpha is None:  # large discs: one distance field each
        vis = (cols > -radius) & (cols < w + radius) & (rows > -radius) & (rows < h + radius)
        for c, r in zip(cols[vis], rows[vis], strict=True):
            _draw_fat_segment(img, float(c), float(r), float(c), float(r), radius, color)
        return
    dr, dc = _disc_offsets(round(min(radius, 4 * _FAT_RADIUS) * 4))
    r = (np.floor(rows).astype(np.int64)[:, None] + dr[None, :]).ravel()
    c = (np.floor(cols).astype(np.int64)[:, None] + dc[None, :]).ravel()
    ok = (r >= 0) & (r < h) & (c >= 0) & (c < w)
    r, c = r[ok], c[ok]
    if alpha is None:
        img[r, c] = color
    else:
        idx = np.unique(r * w + c)
        r, c = np.divmod(idx, w)
        cur = img[r, c].astype(np.float32)
        img[r, c] = (cur * (1 - alpha) + np.asarray(color, np.float32) * alpha).astype(np.uint8)


def _clip_segments(
    x0: np.ndarray, y0: np.ndarray, x1: np.ndarray, y1: np.ndarray, w: int, h: int, pad: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Segments meeting [-pad, w+pad] x [-pad, h+pad]; long ones clipped to it (Liang-Barsky).

    Short segments are only culled (their samples outside the frame are dropped when stamped), so
    the cost stays proportional to the visible length whatever the zoom.
    """
    lo_x, hi_x, lo_y, hi_y = -pad, w + pad, -pad, h + pad
    vis = ~(
        ((x0 < lo_x) & (x1 < lo_x))
        | ((x0 > hi_x) & (x1 > hi_x))
        | ((y0 < lo_y) & (y1 < lo_y))
        | ((y0 > hi_y) & (y1 > hi_y))
    )
    x0, y0, x1, y1 = x0[vis], y0[vis], x1[vis], y1[vis]
    long = np.abs(x1 - x0) + np.abs(y1 - y0) > 0.5 * (w + h)
    if not long.any():
        return x0, y0, x1, y1
    short = ~long
    a, b, c, d = _liang_barsky(x0[long], y0[long], x1[long], y1[long], w, h, pad)
    return (
        np.concatenate([x0[short], a]),
        np.concatenate([y0[short], b]),
        np.concatenate([x1[short], c]),
        np.concatenate([y1[short], d]),
    )


def _liang_barsky(
    x0: np.ndarray, y0: np.ndarray, x1: np.ndarray, y1: np.ndarray, w: int, h: int, pad: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Liang-Barsky clipping of segments to [-pad, w+pad] x [-pad, h+pad] (vectorised)."""
    dx, dy = x1 - x0, y1 - y0
    t0 = np.zeros_like(x0)
    t1 = np.ones_like(x0)
    keep = np.ones(len(x0), dtype=bool)
    for p, q in (
        (-dx, x0 + pad),
        (dx, (w + pad) - x0),
        (-dy, y0 + pad),
        (dy, (h + pad) - y0),
    ):
        par = p == 0
        keep &= ~(par & (q < 0))
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(par, 0.0, q / np.where(par, 1.0, p))
        enter = (p < 0) & ~par
        leave = (p > 0) & ~par
        t0 = np.where(enter, np.maximum(t0, t), t0)
        t1 = np.where(leave, np.minimum(t1, t), t1)
    keep &= t0 <= t1
    return (
        (x0 + t0 * dx)[keep],
        (y0 + t0 * dy)[keep],
        (x0 + t1 * dx)[keep],
        (y0 + t1 * dy)[keep],
    )


def _draw_segments(
    img: np.ndarray,
    x0: np.ndarray,
    y0: np.ndarray,
    x1: np.ndarray,
    y1: np.ndarray,
    color: tuple[int, int, int],
    width: float,
) -> None:
    """Opaque thick segments (round caps) of ``width`` pixels."""
    h, w = img.shape[:2]
    radius = 0.5 * width
    x0, y0, x1, y1 = _clip_segments(x0, y0, x1, y1, w, h, radius + 2.0)
    if len(x0) == 0:
        return
    if radius > _FAT_RADIUS:  # extreme zoom: a distance field per segment, not stamped discs
        for a, b, c, d in zip(x0, y0, x1, y1, strict=True):
            _draw_fat_segment(img, float(a), float(b), float(c), float(d), radius, color)
        return
    length = np.hypot(x1 - x0, y1 - y0)
    n = np.ceil(length / 0.7).astype(np.int64) + 1  # samples per segment, spacing <= 0.7 px
    seg = np.repeat(np.arange(len(x0)), n)
    start = np.cumsum(n) - n
    k = np.arange(int(n.sum())) - np.repeat(start, n)
    t = k / np.maximum(np.repeat(n, n) - 1, 1)
    cols = x0[seg] + t * (x1 - x0)[seg]
    rows = y0[seg] + t * (y1 - y0)[seg]
    _stamp(img, cols, rows, radius, color)


_FAT_RADIUS = 8.0


def _draw_fat_segment(
    img: np.ndarray,
    x0: float,
    y0: float,
    x1: float,
    y1: float,
    radius: float,
    color: tuple[int, int, int],
) -> None:
    h, w = img.shape[:2]
    r0, r1 = max(math.floor(min(y0, y1) - radius), 0), min(math.ceil(max(y0, y1) + radius) + 1, h)
    c0, c1 = max(math.floor(min(x0, x1) - radius), 0), min(math.ceil(max(x0, x1) + radius) + 1, w)
    if r0 >= r1 or c0 >= c1:
        return
    rr, cc = np.ogrid[r0:r1, c0:c1]
    py, px = rr + 0.5 - y0, cc + 0.5 - x0
    dx, dy = x1 - x0, y1 - y0
    ll = dx * dx + dy * dy
    t = np.clip((px * dx + py * dy) / ll, 0.0, 1.0) if ll > 0 else np.zeros((1, 1))
    d2 = (px - t * dx) ** 2 + (py - t * dy) ** 2
    img[r0:r1, c0:c1][d2 <= radius * radius] = color


def _draw_polyline(
    img: np.ndarray, cols: np.ndarray, rows: np.ndarray, color: tuple[int, int, int], width: float
) -> None:
    if len(cols) == 1:
        _stamp(img, cols, rows, 0.5 * width, color)
        return
    _draw_segments(img, cols[:-1], rows[:-1], cols[1:], rows[1:], color, width)


def _box(img: np.ndarray, c: float, r: float, rad: float) -> tuple[int, int, int, int] | None:
    h, w = img.shape[:2]
    r0, r1 = max(math.floor(r - rad), 0), min(math.ceil(r + rad) + 1, h)
    c0, c1 = max(math.floor(c - rad), 0), min(math.ceil(c + rad) + 1, w)
    if r0 >= r1 or c0 >= c1:
        return None
    return r0, r1, c0, c1


def _sector_box(
    img: np.ndarray, c: float, r: float, angle: float, half: float, rad: float
) -> tuple[int, int, int, int] | None:
    """Pixel bounding box of a sector: its apex, arc ends and the arc's axis-extreme points."""
    if half >= 0.5 * math.pi:
        return _box(img, c, r, rad)
    angs = [angle - half, angle + half]
    for k in range(-4, 5):
        a = 0.5 * math.pi * k
        if abs(math.remainder(a - angle, 2 * math.pi)) <= half:
            angs.append(a)
    xs = [c] + [c + rad * math.cos(a) for a in angs]
    ys = [r] + [r - rad * math.sin(a) for a in angs]
    h, w = img.shape[:2]
    r0, r1 = max(math.floor(min(ys)) - 1, 0), min(math.ceil(max(ys)) + 2, h)
    c0, c1 = max(math.floor(min(xs)) - 1, 0), min(math.ceil(max(xs)) + 2, w)
    if r0 >= r1 or c0 >= c1:
        return None
    return r0, r1, c0, c1


def _blend(region: np.ndarray, mask: np.ndarray, color: tuple[int, int, int], a: float) -> None:
    cur = region[mask].astype(np.float32)
    region[mask] = (cur * (1 - a) + np.asarray(color, np.float32) * a).astype(np.uint8)


def _draw_disc(
    img: np.ndarray,
    c: float,
    r: float,
    rad: float,
    color: tuple[int, int, int],
    alpha: float,
    ring: bool = False,
) -> None:
    rad = max(rad, 1.0)
    b = _box(img, c, r, rad)
    if b is None:
        return
    r0, r1, c0, c1 = b
    rr, cc = np.mgrid[r0:r1, c0:c1]
    d2 = (rr + 0.5 - r) ** 2 + (cc + 0.5 - c) ** 2
    region = img[r0:r1, c0:c1]
    _blend(region, d2 <= rad * rad, color, alpha)
    if ring:
        inner = max(rad - 1.5, 0.0)
        region[(d2 <= rad * rad) & (d2 > inner * inner)] = color


def _draw_cone(img: np.ndarray, c: float, r: float, angle: float, half: float, rad: float) -> None:
    """Translucent sector with apex (c, r), axis ``angle`` (world, y up), radius ``rad`` px."""
    b = _sector_box(img, c, r, angle, half, rad)
    if b is not None and half > 0.0:
        r0, r1, c0, c1 = b
        rr, cc = np.ogrid[r0:r1, c0:c1]
        dx = cc + 0.5 - c
        dy = r - (rr + 0.5)  # world y is up, rows go down
        d2 = dx * dx + dy * dy
        along = dx * math.cos(angle) + dy * math.sin(angle)
        cos_h = math.cos(half)
        if half >= math.pi:
            inside = d2 <= rad * rad
        else:
            inside = (d2 <= rad * rad) & (along >= np.sqrt(d2) * cos_h)
        _blend(img[r0:r1, c0:c1], inside, CONE_COLOR, _CONE_ALPHA)
    # the two edges, thin and opaque
    if 0.0 < half < math.pi and rad >= 1.0:
        ends = np.array([angle - half, angle + half])
        ex, ey = c + rad * np.cos(ends), r - rad * np.sin(ends)
        _draw_segments(img, np.full(2, c), np.full(2, r), ex, ey, CONE_COLOR, 1.0)


# --------------------------------------------------------------------------------------------
# text: a 5x8 bitmap font (rows top to bottom, '#' = ink; row 8 holds descenders)

_FONT_SRC = """
A .###. #...# #...# ##### #...# #...# #...#
B ####. #...# #...# ####. #...# #...# ####.
C .###. #...# #.... #.... #.... #...# .###.
D ####. #...# #...# #...# #...# #...# ####.
E ##### #.... #.... ####. #.... #.... #####
F ##### #.... #.... ####. #.... #.... #....
G .###. #...# #.... #.### #...# #...# .####
H #...# #...# #...# ##### #...# #...# #...#
I .###. ..#.. ..#.. ..#.. ..#.. ..#.. .###.
J ..### ...#. ...#. ...#. ...#. #..#. .##..
K #...# #..#. #.#.. ##... #.#.. #..#. #...#
L #.... #.... #.... #.... #.... #.... #####
M #...# ##.## #.#.# #.#.# #...# #...# #...#
N #...# #...# ##..# #.#.# #..## #...# #...#
O .###. #...# #...# #...# #...# #...# .###.
P ####. #...# #...# ####. #.... #.... #....
Q .###. #...# #...# #...# #.#.# #..#. .##.#
R ####. #...# #...# ####. #.#.. #..#. #...#
S .#### #.... #.... .###. ....# ....# ####.
T ##### ..#.. ..#.. ..#.. ..#.. ..#.. ..#..
U #...# #...# #...# #...# #...# #...# .###.
V #...# #...# #...# #...# #...# .#.#. ..#..
W #...# #...# #...# #.#.# #.#.# #.#.# .#.#.
X #...# #...# .#.#. ..#.. .#.#. #...# #...#
Y #...# #...# .#.#. ..#.. ..#.. ..#.. ..#..
Z ##### ....# ...#. ..#.. .#... #.... #####
a ..... ..... .###. ....# .#### #...# .####
b #.... #.... #.##. ##..# #...# #...# ####.
c ..... ..... .###. #.... #.... #...# .###.
d ....# ....# .##.# #..## #...# #...# .####
e ..... ..... .###. #...# ##### #.... .###.
f ..##. .#..# .#... ###.. .#... .#... .#...
g ..... ..... .#### #...# #...# .#### ....# .###.
h #.... #.... #.##. ##..# #...# #...# #...#
i ..#.. ..... .##.. ..#.. ..#.. ..#.. .###.
j ...#. ..... ..##. ...#. ...#. ...#. #..#. .##..
k #.... #.... #..#. #.#.. ##... #.#.. #..#.
l .##.. ..#.. ..#.. ..#.. ..#.. ..#.. .###.
m ..... ..... ##.#. #.#.# #.#.# #.#.# #.#.#
n ..... ..... #.##. ##..# #...# #...# #...#
o ..... ..... .###. #...# #...# #...# .###.
p ..... ..... ####. #...# #...# ####. #.... #....
q ..... ..... .#### #...# #...# .#### ....# ....#
r ..... ..... #.##. ##..# #.... #.... #....
s ..... ..... .###. #.... .###. ....# ####.
t .#... .#... ###.. .#... .#... .#..# ..##.
u ..... ..... #...# #...# #...# #..## .##.#
v ..... ..... #...# #...# #...# .#.#. ..#..
w ..... ..... #...# #...# #.#.# #.#.# .#.#.
x ..... ..... #...# .#.#. ..#.. .#.#. #...#
y ..... ..... #...# #...# #...# .#### ....# .###.
z ..... ..... ##### ...#. ..#.. .#... #####
0 .###. #...# #..## #.#.# ##..# #...# .###.
1 ..#.. .##.. ..#.. ..#.. ..#.. ..#.. .###.
2 .###. #...# ....# ...#. ..#.. .#... #####
3 ##### ...#. ..#.. ...#. ....# #...# .###.
4 ...#. ..##. .#.#. #..#. ##### ...#. ...#.
5 ##### #.... ####. ....# ....# #...# .###.
6 ..##. .#... #.... ####. #...# #...# .###.
7 ##### ....# ...#. ..#.. .#... .#... .#...
8 .###. #...# #...# .###. #...# #...# .###.
9 .###. #...# #...# .#### ....# ...#. .##..
SPACE ..... ..... ..... ..... ..... ..... .....
. ..... ..... ..... ..... ..... .##.. .##..
, ..... ..... ..... ..... .##.. ..#.. .#...
: ..... .##.. .##.. ..... .##.. .##.. .....
; ..... .##.. .##.. ..... .##.. ..#.. .#...
- ..... ..... ..... ##### ..... ..... .....
+ ..... ..#.. ..#.. ##### ..#.. ..#.. .....
= ..... ..... ##### ..... ##### ..... .....
/ ..... ....# ...#. ..#.. .#... #.... .....
\\ ..... #.... .#... ..#.. ...#. ....# .....
( ...#. ..#.. .#... .#... .#... ..#.. ...#.
) .#... ..#.. ...#. ...#. ...#. ..#.. .#...
[ .###. .#... .#... .#... .#... .#... .###.
] .###. ...#. ...#. ...#. ...#. ...#. .###.
{ ...## ..#.. ..#.. .#... ..#.. ..#.. ...##
} ##... ..#.. ..#.. ...#. ..#.. ..#.. ##...
% ##... ##..# ...#. ..#.. .#... #..## ...##
_ ..... ..... ..... ..... ..... ..... #####
' ..#.. ..#.. .#... ..... ..... ..... .....
` .#... ..#.. ..... ..... ..... ..... .....
" .#.#. .#.#. ..... ..... ..... ..... .....
! ..#.. ..#.. ..#.. ..#.. ..#.. ..... ..#..
? .###. #...# ....# ...#. ..#.. ..... ..#..
< ...#. ..#.. .#... #.... .#... ..#.. ...#.
> .#... ..#.. ...#. ....# ...#. ..#.. .#...
* ..... ..#.. #.#.# .###. #.#.# ..#.. .....
# .#.#. .#.#. ##### .#.#. ##### .#.#. .#.#.
| ..#.. ..#.. ..#.. ..#.. ..#.. ..#.. ..#..
^ ..#.. .#.#. #...# ..... ..... ..... .....
~ ..... ..... .#... #.#.# ...#. ..... .....
& .##.. #..#. #.#.. .#... #.#.# #..#. .##.#
@ .###. #...# ....# .##.# #.#.# #.#.# .###.
$ ..#.. .#### #.#.. .###. ..#.# ####. ..#..
° .##.. #..#. .##.. ..... ..... ..... .....
UNKNOWN ##### #...# #...# #...# #...# #...# #####
"""


def _parse_font(src: str) -> dict[str, np.ndarray]:
    font: dict[str, np.ndarray] = {}
    for line in src.strip().splitlines():
        name, *rows = line.split()
        rows += ["....."] * (8 - len(rows))
        ch = {"SPACE": " ", "UNKNOWN": "\0"}.get(name, name)
        font[ch] = np.array([[c == "#" for c in row] for row in rows], dtype=bool)
    return font


_FONT = _parse_font(_FONT_SRC)
_GLYPH_H, _GLYPH_W = 8, 5


@lru_cache(maxsize=256)
def _text_mask(line: str, scale: int) -> np.ndarray:
    """Ink mask of one line: glyphs 5x8 with 1 px spacing, magnified by ``scale``."""
    if not line:
        return np.zeros((_GLYPH_H * scale, 0), dtype=bool)
    unknown = _FONT["\0"]
    cells = []
    for ch in line:
        g = _FONT.get(ch, unknown)
        cells.append(np.pad(g, ((0, 0), (0, 1))))
    m = np.concatenate(cells, axis=1)[:, :-1]
    return np.kron(m, np.ones((scale, scale), dtype=bool)).astype(bool)


def _draw_text_block(img: np.ndarray, lines: list[str], col: int, row: int, scale: int) -> None:
    """Lines of white text on a translucent dark box with its top left at (col, row)."""
    h, w = img.shape[:2]
    masks = [_text_mask(line, scale) for line in lines]
    line_h = (_GLYPH_H + 2) * scale
    box_w = max((m.shape[1] for m in masks), default=0) + 4 * scale
    box_h = line_h * len(masks) + 2 * scale
    r0, r1 = max(row - scale, 0), min(row - scale + box_h, h)
    c0, c1 = max(col - 2 * scale, 0), min(col - 2 * scale + box_w, w)
    if r0 < r1 and c0 < c1:
        region = img[r0:r1, c0:c1]
        region[:] = (region.astype(np.float32) * (1 - _TEXT_BOX_ALPHA)).astype(np.uint8)
    for i, m in enumerate(masks):
        top = row + i * line_h + scale
        mr0, mc0 = max(top, 0), max(col, 0)
        mr1, mc1 = min(top + m.shape[0], h), min(col + m.shape[1], w)
        if mr0 >= mr1 or mc0 >= mc1:
            continue
        sub = m[mr0 - top : mr1 - top, mc0 - col : mc1 - col]
        img[mr0:mr1, mc0:mc1][sub] = TEXT_COLOR
