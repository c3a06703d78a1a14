"""Joint trajectory following for the simulated arm: interpolation of trajectory_msgs points in time."""
from __future__ import annotations

import math

import bisect
from typing import List, Optional, Sequence


class TrajectoryFollower:
    """Holds one active trajectory (a new one replaces it, as Baxter's joint trajectory action does).

    Points are (t, positions, velocities or None) with t the absolute sim time. Between points the
    position is a cubic Hermite spline when both ends carry velocities, otherwise linear. Before the
    first point it moves from where the arm was when the trajectory arrived; after the last it holds.
    """

    def __init__(self, joint_names: Sequence[str]):
        self.joint_names = list(joint_names)
        self.times: List[float] = []
        self.points: List[List[float]] = []
        self.vels: List[Optional[List[float]]] = []

    def clear(self):
        """Drop the active trajectory (the arm then holds its current target)."""
        self.times, self.points, self.vels = [], [], []

    def set(self, now: float, current: Sequence[float], names: Sequence[str], points):
        """points: iterable of (time_from_start_s, positions, velocities-or-empty) in the order of `names`.
        Raises ValueError on malformed input (caller reports it); joints not named keep their current value."""
        idx = {n: i for i, n in enumerate(names)}
        unknown = [n for n in names if n not in self.joint_names]
        if unknown:
            raise ValueError(f"unknown joints: {', '.join(unknown)}")
        if not points:
            raise ValueError("trajectory has no points")
        times, pts, vels = [now], [list(current)], [[0.0] * len(current)]
        last_t = 0.0
        for t, pos, vel in points:
            if len(pos) != len(names):
                raise ValueError(f"point has {len(pos)} positions for {len(names)} joints")
            if vel and len(vel) != len(names):
                raise ValueError(f"point has {len(vel)} velocities for {len(names)} joints")
            if not all(math.isfinite(x) for x in [t, *pos, *vel]):
                raise ValueError("a time, position or velocity is not a finite number")
            if t < last_t:
                raise ValueError("time_from_start must not decrease")
            last_t = t
            full = list(pts[-1])
            fv = [0.0] * len(current) if vel else None
            for j, n in enumerate(self.joint_names):
                if n in idx:
                    full[j] = pos[idx[n]]
                    if vel:
                        fv[j] = vel[idx[n]]
            if t <= 0.0:  # a point at t = 0 replaces the start
                pts[0], vels[0] = full, fv or vels[0]
                continue
            times.append(now + t)
            pts.append(full)
            vels.append(fv)
        self.times, self.points, self.vels = times, pts, vels

    def active(self) -> bool:
        return bool(self.times)

    def done(self, now: float) -> bool:
        return not self.times or now >= self.times[-1]

    def sample(self, now: float) -> Optional[List[float]]:
        if not self.times:
            return None
        if now >= self.times[-1]:
            return list(self.points[-1])
        if now <= self.times[0]:
            return list(self.points[0])
        k = bisect.bisect_right(self.times, now) - 1
        t0, t1 = self.times[k], self.times[k + 1]
        h = t1 - t0
        s = (now - t0) / h
        p0, p1 = self.points[k], self.points[k + 1]
        v0, v1 = self.vels[k], self.vels[k + 1]
        if v0 is None or v1 is None:
            return [a + (b - a) * s for a, b in zip(p0, p1)]
        h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
        return [h00 * a + h10 * h * va + h01 * b + h11 * h * vb for a, b, va, vb in zip(p0, p1, v0, v1)]
