"""Path geometry for the speed planner: arc length, heading and curvature from a noisy polyline.

GPS-like paths (the track centre lines are ~5 m apart) give useless curvature from three-point
formulas, so x(u), y(u) are fitted with a smoothing quintic spline (FITPACK, periodic for closed
loops) whose residual matches the expected point noise; s, heading and kappa come from the spline
evaluated at the kept input points, so per-point attributes (speed limits, stops) stay aligned.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import splev, splprep

from tracked_ems.errors import InputError

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

# The most points a path may have (a scenario file, a route or local path message): 10 km at 5 cm.
MAX_PATH_POINTS = 200_000
# Ends closer than this many median segment lengths make a path a closed loop (auto-detection).
_CLOSE_FACTOR = 1.5
# Quintic: curvature (2nd derivative) stays smooth between knots; cubic doubles the curvature error
# on noisy circles at the same residual.
_SPLINE_DEGREE = 5
# Sub-samples per segment when integrating the spline's speed for arc length (Simpson's rule).
_ARC_SUBSAMPLES = 4
# FITPACK's smoothing fit costs more than linear time in the number of points (knots are added
# and the whole system refitted); a path with more points than this is smoothed in windows of
# this many points, each fitted with _WINDOW_OVERLAP points more on either side and used only in
# its middle, so the work is linear in the path length (1e5 points: ~2 s instead of ~5 s and
# growing as n^1.5). Paths up to this size are fitted in one piece, exactly as before.
_WINDOW_POINTS = 4000
_WINDOW_OVERLAP = 400
# A reversal of the path (out and back along itself): the directions over this many noise std either
# side of a point differ by more than this angle. Real tracks and courses turn at most ~0.2 rad
# between points; a hairpin of any real radius spreads its 180 deg over many.
_CUSP_BASE_NOISE = 10.0
_CUSP_BASE_MIN_M = 1.0  # and over at least this much: noise between close points is no reversal
_CUSP_ANGLE_RAD = math.radians(150.0)
# Path length a pivot turn at a reversal is counted over (its curvature: the heading change over it).
_CUSP_TURN_M = 0.5


@dataclass(frozen=True)
class PathGeometry:
    """Arc length, smoothed position, heading and signed curvature per kept path point.

    ``input_index[i]`` is the index in the caller's arrays of point ``i``: points closer than
    ``min_segment_m`` to the previous kept point were merged into it (and, on a closed loop, a
    last point repeating the first is dropped). ``length_m`` is the length of the whole path,
    including the closing segment back to point 0 when ``closed``.
    """

    s_m: FloatArray
    x_m: FloatArray
    y_m: FloatArray
    heading_rad: FloatArray
    curvature_1pm: FloatArray
    input_index: IntArray
    n_input_points: int
    closed: bool
    length_m: float

    @property
    def n_points(self) -> int:
        return int(self.s_m.size)

    def per_point(self, values: ArrayLike, where: str = "values") -> FloatArray:
        """Map an array given per input point onto the kept points (merged points: the minimum)."""
        arr = np.asarray(values, dtype=np.float64)
        if arr.shape != (self.n_input_points,):
            raise InputError(
                f"{where}: expected one value per input path point ({self.n_input_points}), got shape {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise InputError(f"{where}: contains NaN/Inf")
        return np.minimum.reduceat(arr, self.input_index)


def _validated_xy(x_m: ArrayLike, y_m: ArrayLike) -> tuple[FloatArray, FloatArray]:
    x = np.asarray(x_m, dtype=np.float64)
    y = np.asarray(y_m, dtype=np.float64)
    if x.ndim != 1 or y.ndim != 1 or x.shape != y.shape:
        raise InputError(f"path: x_m and y_m must be 1-D arrays of equal length, got {x.shape} and {y.shape}")
    if x.size > MAX_PATH_POINTS:
        raise InputError(f"path: {x.size} points, more than {MAX_PATH_POINTS}")
    bad = ~(np.isfinite(x) & np.isfinite(y))
    if bad.any():
        raise InputError(f"path: NaN/Inf coordinate at point {int(np.argmax(bad))}")
    return x, y


def _kept_points(x: FloatArray, y: FloatArray, min_segment_m: float) -> IntArray:
    """Indices of points at least ``min_segment_m`` from the previously kept one."""
    keep = [0]
    last_x, last_y = x[0], y[0]
    # Vectorised first guess (most paths have no duplicates), exact sequential merge otherwise.
    if np.all(np.hypot(np.diff(x), np.diff(y)) >= min_segment_m):
        return np.arange(x.size, dtype=np.intp)
    for i in range(1, x.size):
        if np.hypot(x[i] - last_x, y[i] - last_y) >= min_segment_m:
            keep.append(i)
            last_x, last_y = x[i], y[i]
    return np.asarray(keep, dtype=np.intp)


def path_geometry(x_m: ArrayLike, y_m: ArrayLike, closed: bool | None = None, noise_m: float = 0.1,
                  min_segment_m: float = 0.01) -> PathGeometry:
    """Smoothed arc length, heading and curvature of a polyline.

    ``closed=None`` detects a loop when the ends are within 1.5 median segment lengths. ``noise_m``
    is the expected point noise (standard deviation per coordinate); the spline's residual is set
    to match it, so 0 interpolates. Raises ValueError for NaN/Inf, fewer than 2 distinct points or bad settings.
    """
    if not (np.isfinite(noise_m) and noise_m >= 0.0):
        raise InputError(f"path_geometry: noise_m must be finite and >= 0, got {noise_m!r}")
    if not (np.isfinite(min_segment_m) and min_segment_m > 0.0):
        raise InputError(f"path_geometry: min_segment_m must be > 0, got {min_segment_m!r}")
    x_all, y_all = _validated_xy(x_m, y_m)
    if x_all.size < 2:
        raise InputError(f"path: needs at least 2 points, got {x_all.size}")
    index = _kept_points(x_all, y_all, min_segment_m)
    if index.size < 2:
        raise InputError(f"path: needs at least 2 distinct points (all within {min_segment_m} m of the first)")
    x, y = x_all[index], y_all[index]
    seg = np.hypot(np.diff(x), np.diff(y))
    gap = float(np.hypot(x[-1] - x[0], y[-1] - y[0]))
    if closed is None:
        closed = index.size >= 4 and gap <= _CLOSE_FACTOR * float(np.median(seg))
    if closed:
        if gap < min_segment_m:  # last point repeats the first
            index, x, y = index[:-1], x[:-1], y[:-1]
        if index.size < 3:
            raise InputError(f"path: a closed loop needs at least 3 distinct points, got {index.size}")
    cusps = _cusp_indices(x, y, closed, noise_m)
    if cusps.size:
        return _geometry_with_cusps(x, y, index, x_all.size, closed, noise_m, cusps)
    return _spline_geometry(x, y, index, x_all.size, closed, noise_m)


def _cusp_indices(x: FloatArray, y: FloatArray, closed: bool, noise_m: float) -> IntArray:
    """Points where the path reverses (a zero-width U-turn): the direction arriving over the last
    ``_CUSP_BASE_NOISE`` x noise (at least 1 m, one segment) and the one leaving over as much ahead differ by
    more than ``_CUSP_ANGLE_RAD``. A spline through such a point would smooth the turn away (an
    out-and-back line has curvature 0); one point per reversal (the sharpest)."""
    n = x.size
    pad = n if closed else 0
    xs = np.concatenate((x[n - pad:], x, x[:pad])) if closed else x
    ys = np.concatenate((y[n - pad:], y, y[:pad])) if closed else y
    chord = np.concatenate(([0.0], np.cumsum(np.hypot(np.diff(xs), np.diff(ys)))))
    base = max(_CUSP_BASE_NOISE * noise_m, _CUSP_BASE_MIN_M)
    i = np.arange(pad, pad + n)
    ahead = np.maximum(np.searchsorted(chord, chord[i] + base, side="left"), i + 1)
    behind = np.minimum(np.searchsorted(chord, chord[i] - base, side="right") - 1, i - 1)
    ok = (ahead < xs.size) & (behind >= 0)
    i, ahead, behind = i[ok], ahead[ok], behind[ok]
    ax, ay = xs[i] - xs[behind], ys[i] - ys[behind]
    bx, by = xs[ahead] - xs[i], ys[ahead] - ys[i]
    cos = (ax * bx + ay * by) / np.maximum(np.hypot(ax, ay) * np.hypot(bx, by), 1e-300)
    sharp = cos < math.cos(_CUSP_ANGLE_RAD)
    if not sharp.any():
        return np.zeros(0, dtype=np.intp)
    idx, c = i[sharp] - pad, cos[sharp]
    # one per run of neighbouring candidates: the sharpest
    run = np.concatenate(([0], np.cumsum(np.diff(idx) > 1)))
    order = np.lexsort((c, run))
    first = np.concatenate(([True], np.diff(run[order]) > 0))
    return np.asarray(np.sort(idx[order][first]), dtype=np.intp)


def _geometry_with_cusps(x: FloatArray, y: FloatArray, index: IntArray, n_input: int, closed: bool,
                         noise_m: float, cusps: IntArray) -> PathGeometry:
    """Each stretch between reversals smoothed on its own; at a reversal the curvature of a pivot turn:
    the heading change over at most ``_CUSP_TURN_M`` of path, so eq. (1) slows the vehicle to about
    the curve floor there, as it turns around."""
    n = x.size
    order = np.roll(np.arange(n), -int(cusps[0])) if closed else np.arange(n)
    if closed:
        order = np.append(order, order[0])  # the loop opened at its first reversal
    at = np.empty(n, dtype=np.intp)
    at[order[:n]] = np.arange(n)  # position of each point in the driving order
    cuts = sorted({0, order.size - 1, *(int(at[c]) for c in cusps)})
    px_parts, py_parts, head_parts, kappa_parts, s_parts = [], [], [], [], []
    s0 = 0.0
    for k, (a, b) in enumerate(zip(cuts[:-1], cuts[1:])):
        piece = order[a:b + 1]
        g = _spline_geometry(x[piece], y[piece], np.arange(piece.size), piece.size, False, noise_m)
        last = k == len(cuts) - 2
        keep = slice(0, None if last else -1)  # a cut point is the start of the next stretch
        px_parts.append(g.x_m[keep])
        py_parts.append(g.y_m[keep])
        head_parts.append(g.heading_rad[keep])
        kappa_parts.append(g.curvature_1pm[keep])
        s_parts.append(s0 + g.s_m[keep])
        s0 += g.length_m
    px, py, heading = np.concatenate(px_parts), np.concatenate(py_parts), np.concatenate(head_parts)
    kappa, s = np.concatenate(kappa_parts), np.concatenate(s_parts)
    seg = np.hypot(np.diff(x[order]), np.diff(y[order]))
    for c in cuts[1:-1] + ([0] if closed else []):
        before = order[c - 1] if c > 0 else order[-2]
        after = order[c + 1]
        turn = math.atan2(y[after] - y[order[c]], x[after] - x[order[c]]) - math.atan2(
            y[order[c]] - y[before], x[order[c]] - x[before])
        turn = (turn + math.pi) % (2.0 * math.pi) - math.pi
        share = min(0.5 * (seg[c - 1 if c > 0 else -1] + seg[c]), _CUSP_TURN_M)
        kappa[c] = math.copysign(max(abs(turn), math.pi / 2), turn if turn != 0.0 else 1.0) / share
    if closed:  # back to the caller's point order, s from point 0
        px, py, heading, kappa, s = (a[:-1] for a in (px, py, heading, kappa, s))
        back = np.argsort(order[:-1])
        px, py, heading, kappa, s = (a[back] for a in (px, py, heading, kappa, s))
        s = (s - s[0]) % s0
    return PathGeometry(s_m=np.asarray(s, dtype=np.float64), x_m=px, y_m=py, heading_rad=heading,
                        curvature_1pm=np.asarray(kappa, dtype=np.float64), input_index=index,
                        n_input_points=n_input, closed=closed, length_m=float(s0))


def _simpson_lengths(tck: object, u: FloatArray) -> FloatArray:
    """Arc length of the spline over each interval of ``u``: Simpson's rule on |r'(u)| over sub-samples."""
    fine = np.linspace(0.0, 1.0, 2 * _ARC_SUBSAMPLES + 1)
    uu = (u[:-1, None] + np.diff(u)[:, None] * fine[None, :]).ravel()
    fx, fy = splev(uu, tck, der=1)
    g = np.hypot(fx, fy).reshape(-1, fine.size)
    w = np.ones(fine.size)
    w[1:-1:2], w[2:-1:2] = 4.0, 2.0
    return np.asarray((g @ w) * np.diff(u) / (3.0 * (fine.size - 1)), dtype=np.float64)


def _windowed_fit(xs: FloatArray, ys: FloatArray, first: int, stop: int,
                  noise_m: float) -> tuple[list[FloatArray], FloatArray]:
    """Open smoothing fits over windows of ``xs, ys``: position, 1st and 2nd derivative (px, py,
    dx, dy, ddx, ddy) at points ``first .. stop-1`` and the arc length of the segments starting there
    (those whose end point exists)."""
    parts: list[list[FloatArray]] = [[] for _ in range(6)]
    lengths: list[FloatArray] = []
    for a in range(first, stop, _WINDOW_POINTS):
        b = min(a + _WINDOW_POINTS, stop)
        lo, hi = max(0, a - _WINDOW_OVERLAP), min(xs.size, b + _WINDOW_OVERLAP + 1)
        wx, wy = xs[lo:hi], ys[lo:hi]
        u = np.concatenate(([0.0], np.cumsum(np.hypot(np.diff(wx), np.diff(wy)))))
        m = wx.size
        tck, _ = splprep([wx, wy], u=u, s=2.0 * m * noise_m**2, k=min(_SPLINE_DEGREE, m - 1), quiet=1)
        at = u[a - lo:b - lo]
        for part, values in zip(parts, (*splev(at, tck), *splev(at, tck, der=1), *splev(at, tck, der=2))):
            part.append(np.asarray(values, dtype=np.float64))
        lengths.append(_simpson_lengths(tck, u[a - lo:min(b - lo + 1, m)]))
    return [np.concatenate(part) for part in parts], np.concatenate(lengths)


def _windowed_geometry(x: FloatArray, y: FloatArray, closed: bool, noise_m: float) -> tuple[
        FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """px, py, dx, dy, ddx, ddy per point and the segment lengths (n of a loop, n - 1 open), by windows.

    A closed loop is unrolled with ``_WINDOW_OVERLAP`` points of wrap-around on each side, so its
    seam is smoothed like any other place."""
    n = x.size
    if not closed:
        values, seg_len = _windowed_fit(x, y, 0, n, noise_m)
        return (*values, seg_len)  # type: ignore[return-value]
    pad = _WINDOW_OVERLAP
    xs = np.concatenate((x[n - pad:], x, x[:pad + 1]))
    ys = np.concatenate((y[n - pad:], y, y[:pad + 1]))
    values, seg_len = _windowed_fit(xs, ys, pad, pad + n, noise_m)
    return (*values, seg_len)  # type: ignore[return-value]


def _spline_geometry(x: FloatArray, y: FloatArray, index: IntArray, n_input: int, closed: bool,
                     noise_m: float) -> PathGeometry:
    n = x.size
    if n > _WINDOW_POINTS:
        px, py, dx, dy, ddx, ddy, seg_len = _windowed_geometry(x, y, closed, noise_m)
        return _geometry_from(px, py, dx, dy, ddx, ddy, seg_len, index, n_input, closed)
    if closed:
        xs, ys = np.append(x, x[0]), np.append(y, y[0])
    else:
        xs, ys = x, y
    chord = np.hypot(np.diff(xs), np.diff(ys))
    u = np.concatenate(([0.0], np.cumsum(chord)))
    m = xs.size
    degree = min(_SPLINE_DEGREE, m - 1) if not closed else min(_SPLINE_DEGREE, n - 1)
    smoothing = 2.0 * m * noise_m**2  # FITPACK sums squared x and y residuals: 2 sigma^2 per point
    tck, _ = splprep([xs, ys], u=u, s=smoothing, k=degree, per=1 if closed else 0, quiet=1)
    u_eval = u[:n] if closed else u
    dx, dy = splev(u_eval, tck, der=1)
    px, py = splev(u_eval, tck)
    if degree >= 2:
        ddx, ddy = splev(u_eval, tck, der=2)
    else:
        ddx, ddy = np.zeros(n), np.zeros(n)
    # Arc length of the spline: Simpson's rule on |r'(u)| over sub-samples of each chord interval.
    return _geometry_from(px, py, dx, dy, ddx, ddy, _simpson_lengths(tck, u), index, n_input, closed)


def _geometry_from(px: FloatArray, py: FloatArray, dx: FloatArray, dy: FloatArray, ddx: FloatArray,
                   ddy: FloatArray, seg_len: FloatArray, index: IntArray, n_input: int,
                   closed: bool) -> PathGeometry:
    n = index.size
    speed = np.hypot(dx, dy)
    if np.any(speed <= 0.0):
        raise InputError("path: the smoothed path has a cusp (zero tangent); lower noise_m or check the points")
    curvature = (dx * ddy - dy * ddx) / speed**3
    s_all = np.concatenate(([0.0], np.cumsum(seg_len)))
    s = s_all[:n]
    length = float(s_all[-1])
    return PathGeometry(
        s_m=s, x_m=np.asarray(px, dtype=np.float64), y_m=np.asarray(py, dtype=np.float64),
        heading_rad=np.arctan2(dy, dx), curvature_1pm=np.asarray(curvature, dtype=np.float64),
        input_index=index, n_input_points=n_input, closed=closed, length_m=length)


def local_path_geometry(x_m: ArrayLike, y_m: ArrayLike, noise_m: float, min_segment_m: float,
                        s_m: ArrayLike | None = None, curvature_1pm: ArrayLike | None = None) -> PathGeometry:
    """An open local path's geometry: the arc length and curvature the autonomy stack sent with
    it when given (exactly the path it planned on), else smoothed from the points (path_geometry)."""
    if s_m is None or curvature_1pm is None:
        return path_geometry(x_m, y_m, closed=False, noise_m=noise_m, min_segment_m=min_segment_m)
    x, y = _validated_xy(x_m, y_m)
    s, kappa = np.asarray(s_m, dtype=np.float64), np.asarray(curvature_1pm, dtype=np.float64)
    if s.shape != x.shape or kappa.shape != x.shape:
        raise InputError(f"local path: {x.size} points but {s.size} arc lengths and {kappa.size} curvatures")
    heading = np.arctan2(np.diff(y), np.diff(x))
    n = x.size
    return PathGeometry(s_m=s, x_m=x, y_m=y, heading_rad=np.append(heading, heading[-1]), curvature_1pm=kappa,
                        input_index=np.arange(n), n_input_points=n, closed=False, length_m=float(s[-1] - s[0]))


def arc_length_on_path_m(x_m: float, y_m: float, path_x_m: ArrayLike, path_y_m: ArrayLike, path_s_m: ArrayLike,
                         near_s_m: float | None = None, search_m: tuple[float, float] = (20.0, 100.0)) -> float:
    """Cartesian position -> arc length on a polyline path (its nearest point; Frenet s); beyond the
    last point the last segment is extended, so a position past the end gives s > path_s_m[-1].

    With ``near_s_m`` only segments within ``search_m`` (behind, ahead) of it are searched, so a
    path that comes back near itself cannot make the vehicle jump; the whole path otherwise.
    """
    px, py, ps = (np.asarray(a, dtype=np.float64) for a in (path_x_m, path_y_m, path_s_m))
    if px.size < 2:
        raise InputError("arc_length_on_path_m: the path needs at least 2 points")
    x0, y0, s0 = px[:-1], py[:-1], ps[:-1]
    dx, dy, ds = np.diff(px), np.diff(py), np.diff(ps)
    length_sq = np.maximum(dx * dx + dy * dy, 1e-300)
    u_max = np.ones(dx.size)
    u_max[-1] = np.inf  # past the last point: s beyond the end (the caller can tell it overshot)
    u = np.clip(((x_m - x0) * dx + (y_m - y0) * dy) / length_sq, 0.0, u_max)
    dist_sq = (x0 + u * dx - x_m) ** 2 + (y0 + u * dy - y_m) ** 2
    s_candidate = s0 + u * ds
    if near_s_m is not None:
        behind, ahead = search_m
        outside = (s_candidate < near_s_m - behind) | (s_candidate > near_s_m + ahead)
        if not outside.all():
            dist_sq = np.where(outside, np.inf, dist_sq)
    return float(s_candidate[int(np.argmin(dist_sq))])
