"""The known map as a localisation landmark: a signed distance field of the walls and scan matching.

Why not point landmarks (wall corners, door posts)? In an office built from grid walls every beam
that hits a wall carries information, while corners are few in a corridor and a corner picked out
of a 1-degree scan at 3 m is only known to ~5 cm. So the measurement here uses all beams: each
beam end point should lie on a wall, i.e. where the map's signed distance to the nearest wall
surface is zero. Gauss-Newton on those residuals (robust weights, beams far from any wall --
walkers, clutter -- dropped) turns one scan into a pose measurement ``z = (x, y, theta)`` whose
covariance is ``sigma^2 (J^T W J)^-1``: tight across a corridor, loose along it. The map comes
in as plain data (an occupancy grid and a cell size); nav never reads map files.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from bus.errors import BadInputError

FloatArray = NDArray[np.float64]


class MapField:
    """Signed distance (metres) to the nearest wall surface: positive in free space.

    Args:
        occupied: Bool grid ``[height, width]``, True where a cell is wall (indexed ``[y, x]``).
        cell_size: Cell edge, metres; cell (x, y) spans ``[x, x+1) * cell_size`` in world x.
        resolution: Field pixel size, metres; must divide `cell_size`.
        border: Cells of wall assumed around the grid (the world walls its edge in).
    """

    def __init__(self, occupied: NDArray[np.bool_], cell_size: float, resolution: float = 0.05,
                 border: int = 1) -> None:
        occ = np.asarray(occupied, dtype=bool)
        if occ.ndim != 2 or occ.size == 0:
            raise BadInputError(f"map field: occupancy grid must be 2-D and non-empty, "
                                f"not shape {occ.shape}")
        if not (cell_size > 0.0 and math.isfinite(cell_size)):
            raise BadInputError(f"map field: cell_size must be positive, not {cell_size}")
        k = round(cell_size / resolution)
        if k < 1 or abs(k * resolution - cell_size) > 1e-9 * max(1.0, cell_size):
            raise BadInputError(f"map field: resolution {resolution} must divide cell_size "
                                f"{cell_size}")
        padded = np.pad(occ, border, constant_values=True)
        fine = np.kron(padded, np.ones((k, k), dtype=bool))
        d_out = ndimage.distance_transform_edt(~fine)
        d_in = ndimage.distance_transform_edt(fine)
        # Pixel centres sit half a pixel from the surface between a free and a wall pixel.
        sdf = np.where(fine, -(d_in - 0.5), d_out - 0.5) * resolution
        self.values = sdf.astype(np.float64)
        self.resolution = resolution
        self.origin = (-border * cell_size, -border * cell_size)
        self.shape = self.values.shape
        self._flat = self.values.ravel()

    def evaluate(self, x: FloatArray, y: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Bilinear signed distance and its gradient at world points (arrays of equal shape)."""
        res = self.resolution
        h, w = self.shape
        u = np.clip((x - self.origin[0]) / res - 0.5, 0.0, w - 1.000001)
        v = np.clip((y - self.origin[1]) / res - 0.5, 0.0, h - 1.000001)
        j0 = u.astype(np.int64)  # u, v >= 0, so truncation is floor
        i0 = v.astype(np.int64)
        fx = u - j0
        fy = v - i0
        flat = self._flat
        k = i0 * w + j0
        f00 = flat.take(k)
        f01 = flat.take(k + 1)
        f10 = flat.take(k + w)
        f11 = flat.take(k + w + 1)
        a = f00 + fx * (f01 - f00)
        b = f10 + fx * (f11 - f10)
        value = a + fy * (b - a)
        gx = ((1.0 - fy) * (f01 - f00) + fy * (f11 - f10)) / res
        gy = (b - a) / res
        return value, gx, gy


@dataclass(frozen=True, slots=True)
class MatchResult:
    """One scan matched against the map."""

    pose: FloatArray
    """Matched pose ``[x, y, theta]``."""
    covariance: FloatArray
    """3x3 covariance of the matched pose."""
    inliers: int
    """Beams explained by the map (|signed distance| under the cut-off)."""
    valid: int
    """Beams with a return."""
    rms: float
    """RMS residual of the inliers, metres."""

    @property
    def inlier_fraction(self) -> float:
        """Share of returning beams explained by the map."""
        return self.inliers / self.valid if self.valid else 0.0


@dataclass(frozen=True, slots=True)
class MatcherSettings:
    """Scan-matching parameters."""

    sigma: float = 0.02
    """Effective per-beam residual std, metres (range noise plus unmodelled effects)."""
    cutoff: float = 0.2
    """Beams whose end point is farther than this from any wall are outliers (walkers)."""
    huber: float = 0.04
    """Residual beyond which a beam's weight falls off as 1/|r| (metres)."""
    iterations: int = 3
    """Gauss-Newton iterations (the prediction is close, so few suffice)."""
    stride: int = 2
    """Use every `stride`-th beam (180 of 360 beams: half the cost, ample for a 5 cm target)."""
    min_inliers: int = 20
    """Fewer inliers than this and the scan yields no measurement."""
    damping: float = 1e-4
    """Levenberg damping on the normal equations; also bounds the covariance in flat directions."""


class ScanMatcher:
    """Matches planar scans (robot frame, beams from the robot centre) against a `MapField`."""

    def __init__(self, field: MapField, settings: MatcherSettings | None = None) -> None:
        self.field = field
        self.settings = settings or MatcherSettings()

    def match(self, ranges: FloatArray, angle_min: float, angle_increment: float,
              range_max: float, guess: FloatArray, range_min: float = 0.0
              ) -> MatchResult | None:
        """Refine `guess` = ``[x, y, theta]`` so the beam end points fall on walls.

        Returns None when too few beams are explained by the map to say anything.
        """
        st = self.settings
        r = np.asarray(ranges, dtype=float)[:: st.stride]
        ang = angle_min + angle_increment * np.arange(0, len(ranges), st.stride)
        ok = (r > range_min) & (r < range_max - 1e-6) & np.isfinite(r)
        r, ang = r[ok], ang[ok]
        if r.size < st.min_inliers:
            return None
        px, py = r * np.cos(ang), r * np.sin(ang)
        pose = np.asarray(guess, dtype=float).copy()
        h = np.eye(3)
        inl = np.zeros(r.shape, dtype=bool)
        f = np.zeros(r.shape)
        for _ in range(st.iterations):
            c, s = math.cos(pose[2]), math.sin(pose[2])
            wx = pose[0] + c * px - s * py
            wy = pose[1] + s * px + c * py
            f, gx, gy = self.field.evaluate(wx, wy)
            af = np.abs(f)
            inl = af < st.cutoff
            if int(inl.sum()) < st.min_inliers:
                return None
            w = np.where(af <= st.huber, 1.0, st.huber / np.maximum(af, 1e-12)) * inl
            jt = gx * (-s * px - c * py) + gy * (c * px - s * py)
            jac = np.stack([gx, gy, jt], axis=1)
            wj = jac * w[:, None]
            h = jac.T @ wj
            g = wj.T @ f
            step = -np.linalg.solve(h + st.damping * np.eye(3), g)
            pose = pose + step
            if float(np.abs(step[:2]).max()) < 1e-4 and abs(float(step[2])) < 1e-4:
                break
        n_in = int(inl.sum())
        cov = st.sigma**2 * np.linalg.inv(h + st.damping * np.eye(3))
        rms = float(np.sqrt(np.mean(f[inl] ** 2))) if n_in else math.inf
        pose[2] = math.atan2(math.sin(pose[2]), math.cos(pose[2]))
        return MatchResult(pose=pose, covariance=0.5 * (cov + cov.T), inliers=n_in,
                           valid=int(r.size), rms=rms)

    def unexplained_points(self, ranges: FloatArray, angle_min: float, angle_increment: float,
                           range_max: float, pose: FloatArray, margin: float = 0.15
                           ) -> FloatArray:
        """World (x, y), shape (n, 2), of beam end points farther than `margin` from any wall.

        Those are obstacles that are not in the map, e.g. walkers.
        """
        r = np.asarray(ranges, dtype=float)
        ang = angle_min + angle_increment * np.arange(len(r))
        ok = (r < range_max - 1e-6) & np.isfinite(r)
        r, ang = r[ok], ang[ok] + float(pose[2])
        wx = float(pose[0]) + r * np.cos(ang)
        wy = float(pose[1]) + r * np.sin(ang)
        f, _, _ = self.field.evaluate(wx, wy)
        keep = np.abs(f) > margin
        return np.stack([wx[keep], wy[keep]], axis=1)
