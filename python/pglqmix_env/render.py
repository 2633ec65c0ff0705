"""RGB pictures of an episode for ``render()``: a top view (obstacle height as grey level) and
a side view (x against z), UAVs as coloured squares, targets as rings of the same colour.
Only drawing: positions, targets and the obstacle grid come from the Rust environment."""

from __future__ import annotations

import numpy as np

#: One colour per UAV (cycled beyond ten).
PALETTE = np.array(
    [
        [230, 25, 75], [60, 180, 75], [0, 130, 200], [245, 130, 48], [145, 30, 180],
        [70, 240, 240], [240, 50, 230], [210, 245, 60], [250, 190, 212], [0, 128, 128],
    ],
    dtype=np.uint8,
)
CELL = 8  # pixels per voxel
GAP = 4  # pixels between the two views


def _view(occupancy: np.ndarray, axis: int) -> np.ndarray:
    """Grey image of a projection: darker where obstacles reach further towards the viewer."""
    depth = occupancy.shape[axis]
    # index of the topmost (or nearest) obstacle voxel + 1, 0 where the column is free
    idx = np.arange(1, depth + 1).reshape([-1 if a == axis else 1 for a in range(3)])
    top = (occupancy * idx).max(axis=axis)
    grey = 235 - (top / depth * 170).astype(np.int32)
    img = np.repeat(grey[..., None], 3, axis=-1).astype(np.uint8)
    return img


def _mark(img: np.ndarray, u: int, v: int, colour: np.ndarray, ring: bool) -> None:
    r0, c0 = v * CELL, u * CELL
    if ring:
        img[r0 : r0 + CELL, c0 : c0 + CELL][[0, -1], :] = colour
        img[r0 : r0 + CELL, c0 : c0 + CELL][:, [0, -1]] = colour
    else:
        img[r0 + 1 : r0 + CELL - 1, c0 + 1 : c0 + CELL - 1] = colour


def render_rgb(blocked_zyx: np.ndarray, positions: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """``[H, W, 3]`` uint8: top view (rows y, columns x) beside a side view (rows z from the
    top, columns x). ``blocked_zyx``: ``[nz, ny, nx]`` bool; ``positions``, ``targets``:
    ``[N, 3]`` (x, y, z)."""
    nz, ny, nx = blocked_zyx.shape
    top = _view(blocked_zyx, axis=0)  # [ny, nx]
    side = _view(blocked_zyx, axis=1)[::-1]  # [nz, nx], z up
    views = []
    for img, (ax_u, ax_v, flip) in ((top, (0, 1, False)), (side, (0, 2, True))):
        img = np.kron(img, np.ones((CELL, CELL, 1), dtype=np.uint8))
        rows = img.shape[0] // CELL
        # Targets first, then UAVs (a UAV hides a ring in the same column).
        for points, ring in ((targets, True), (positions, False)):
            for i, q in enumerate(points):
                u, v = int(q[ax_u]), int(q[ax_v])
                if flip:
                    v = rows - 1 - v
                if 0 <= u < nx and 0 <= v < rows:
                    _mark(img, u, v, PALETTE[i % len(PALETTE)], ring)
        views.append(img)
    h = max(v.shape[0] for v in views)
    out = np.full((h, sum(v.shape[1] for v in views) + GAP, 3), 255, dtype=np.uint8)
    out[: views[0].shape[0], : views[0].shape[1]] = views[0]
    out[: views[1].shape[0], views[0].shape[1] + GAP :] = views[1]
    return out
