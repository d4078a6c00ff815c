"""The environments' ``rgb_array`` frame: yaw rate (blue) and target yaw rate (red) [deg/s]
over the episode, drawn with numpy alone (no plotting library at run time)."""

from __future__ import annotations

import numpy as np

HEIGHT, WIDTH = 200, 320
_MARGIN = 12
_BLUE = np.array([31, 119, 180], dtype=np.uint8)
_RED = np.array([214, 39, 40], dtype=np.uint8)


def _line(img, x, y, color):
    """Draws the polyline (x, y) in pixel coordinates, 2 px wide."""
    if len(x) == 0:
        return
    if len(x) == 1:
        xs, ys = x, y
    else:
        seg = np.maximum(np.abs(np.diff(x)), np.abs(np.diff(y))).astype(int) + 1
        xs = np.concatenate([np.linspace(x[i], x[i + 1], s, endpoint=False)
                             for i, s in enumerate(seg)] + [x[-1:]])
        ys = np.concatenate([np.linspace(y[i], y[i + 1], s, endpoint=False)
                             for i, s in enumerate(seg)] + [y[-1:]])
    xi = np.clip(np.round(xs).astype(int), 0, img.shape[1] - 1)
    yi = np.clip(np.round(ys).astype(int), 0, img.shape[0] - 1)
    for dx, dy in ((0, 0), (1, 0), (0, 1), (1, 1)):
        img[np.clip(yi + dy, 0, img.shape[0] - 1), np.clip(xi + dx, 0, img.shape[1] - 1)] = color


def plot_yaw_rate(trace: np.ndarray, t_end: float) -> np.ndarray:
    """A (200, 320, 3) uint8 frame of ``trace`` rows (time [s], yaw rate, target [rad/s]) on
    a time axis from 0 to ``t_end``; the vertical scale fits the data (at least +-10 deg/s),
    a grey line marks zero."""
    img = np.full((HEIGHT, WIDTH, 3), 255, dtype=np.uint8)
    w, h = WIDTH - 2 * _MARGIN, HEIGHT - 2 * _MARGIN
    img[_MARGIN:_MARGIN + h, _MARGIN] = 0
    img[_MARGIN + h, _MARGIN:_MARGIN + w] = 0
    trace = np.asarray(trace, dtype=float).reshape(-1, 3)
    deg = np.degrees(trace[:, 1:]) if len(trace) else np.zeros((0, 2))
    top = max(10.0, float(np.max(np.abs(deg))) if deg.size else 10.0)
    x = _MARGIN + trace[:, 0] / max(t_end, 1e-9) * w

    def py(v):
        return _MARGIN + h / 2 - v / top * (h / 2)

    img[int(round(py(0.0))), _MARGIN:_MARGIN + w] = 180
    _line(img, x, py(deg[:, 1]), _RED)
    _line(img, x, py(deg[:, 0]), _BLUE)
    return img
