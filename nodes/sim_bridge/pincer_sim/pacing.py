"""How fast the simulator may step: a real-time factor target, and the graph keeping up with the camera.

No ROS here: sim_bridge feeds it the stamps of the frames it publishes and of the per-frame results the
perception nodes publish, and asks before each render whether the graph is too far behind.
"""
from __future__ import annotations

import math
from collections import deque


def parse_rtf(value) -> float:
    """The real_time_factor parameter as a number: a positive factor, or 0.0 for as fast as possible
    ('max' or 0). Raises ValueError with the reason for anything else."""
    if isinstance(value, str):
        v = value.strip().lower()
        if v == "max":
            return 0.0
        try:
            value = float(v)
        except ValueError:
            raise ValueError(f"real_time_factor must be a positive number or 'max', got '{value}'") from None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
        raise ValueError(f"real_time_factor must be a positive number or 'max', got {value!r}")
    return float(value)


def steps_per_sample(physics_hz: float, hz: float) -> tuple[int, float]:
    """A stream asked for at `hz` is published every n-th physics step: n = round(physics_hz / hz), at least
    1. Returns n and the rate the stream then runs at, physics_hz / n (120 Hz for 100 asked at 240 Hz)."""
    n = max(1, int(round(physics_hz / hz)))
    return n, physics_hz / n


def rate_mismatch(physics_hz: float, hz: float) -> str | None:
    """None when `hz` divides `physics_hz` (to 0.1 %), else the effective rate in words."""
    n, eff = steps_per_sample(physics_hz, hz)
    if abs(eff - hz) <= 1e-3 * hz:
        return None
    every = "every step" if n == 1 else f"every {n} steps"
    return f"{hz:g} Hz does not divide physics_hz {physics_hz:g}: it runs at {eff:g} Hz ({every})"


class KeepUp:
    """Holds the next camera frame until every watched topic has answered the frame `lag_frames` before the
    last one published: with lag 1, the perception nodes work on frame k-1 while the simulator steps and
    renders frame k, and never further behind. A topic that does not answer within the wait (its node is
    slow, dead or publishes nothing for that frame) is counted as a stall and not waited on again until it
    delivers a stamp at least as new as the frame it missed, so a lost node slows the simulator once, not
    at every frame. A watched topic must answer every frame: one that answers some frames only (a node with
    a rate limit, like tool_id's max_rate_hz) would stall the simulator and does not belong in the list.
    Stamps are integer nanoseconds."""

    def __init__(self, topics, lag_frames: int = 1):
        if lag_frames < 0:
            raise ValueError("keep_up_lag_frames must be >= 0")
        self.topics = list(dict.fromkeys(topics))
        self.lag = int(lag_frames)
        self.sent: deque[int] = deque(maxlen=self.lag + 1)
        self.last: dict[str, int] = {}
        self.skipped: dict[str, int] = {}  # topic -> the frame stamp it must reach to be waited on again
        self.stalls = {t: 0 for t in self.topics}
        self.waits = 0
        self.wait_s = 0.0

    def frame_sent(self, stamp_ns: int) -> None:
        self.sent.append(int(stamp_ns))

    def answered(self, topic: str, stamp_ns: int) -> None:
        s = int(stamp_ns)
        if s > self.last.get(topic, -1):
            self.last[topic] = s
        need = self.skipped.get(topic)
        if need is not None and s >= need:
            del self.skipped[topic]

    def due(self) -> int | None:
        """The stamp every watched topic must have answered before the next frame, or None (too few frames)."""
        return self.sent[0] if len(self.sent) > self.lag else None

    def behind(self, live) -> list[str]:
        """The live watched topics that have not answered the due frame (and are not skipped)."""
        due = self.due()
        if due is None:
            return []
        return [t for t in self.topics if t in live and t not in self.skipped and self.last.get(t, -1) < due]

    def stalled(self, topics) -> None:
        due = self.due()
        for t in topics:
            self.stalls[t] = self.stalls.get(t, 0) + 1
            self.skipped[t] = due if due is not None else 0

    def waited(self, seconds: float) -> None:
        if seconds > 0:
            self.waits += 1
            self.wait_s += seconds
