"""Speed along a straight segment as RAPID ``MoveL ... fine`` produces it (thesis fig 5.5).

ABB's planner accelerates almost in a step, holds the programmed speed and stops
exactly at the target ("fine"). cornerlab uses raised-cosine ramps of duration
``ramp_time`` so the acceleration is continuous (a real drive cannot step torque).
"""

import dataclasses as dc

import numpy as np


@dc.dataclass
class SegmentProfile:
    length: float  # m
    speed: float  # m/s, the constant cruise speed
    ramp_time: float  # s, each of the two ramps

    def __post_init__(self):
        if self.length <= 0 or self.speed <= 0 or self.ramp_time < 0:
            raise ValueError(f"segment profile needs length, speed > 0 and ramp_time >= 0, got "
                             f"{self.length}, {self.speed}, {self.ramp_time}")
        if self.speed * self.ramp_time > self.length:
            raise ValueError(f"segment of {self.length} m too short to reach {self.speed} m/s "
                             f"with {self.ramp_time} s ramps")

    @property
    def duration(self) -> float:
        # Each raised-cosine ramp covers speed*ramp_time/2.
        return self.ramp_time + self.length / self.speed

    @property
    def peak_acceleration(self) -> float:
        return np.pi * self.speed / (2 * self.ramp_time) if self.ramp_time > 0 else np.inf

    def evaluate(self, t):
        """Distance s, speed sd and acceleration sdd along the segment at times t."""
        t = np.clip(np.asarray(t, float), 0.0, self.duration)
        v, tr, T = self.speed, self.ramp_time, self.duration
        s = np.empty_like(t)
        sd = np.empty_like(t)
        sdd = np.empty_like(t)
        up = t < tr
        down = t > T - tr
        mid = ~(up | down)
        if tr > 0:
            w = np.pi / tr
            tu = t[up]
            s[up] = 0.5 * v * (tu - np.sin(w * tu) / w)
            sd[up] = 0.5 * v * (1 - np.cos(w * tu))
            sdd[up] = 0.5 * v * w * np.sin(w * tu)
            td = T - t[down]  # mirror image of the ramp up
            s[down] = self.length - 0.5 * v * (td - np.sin(w * td) / w)
            sd[down] = 0.5 * v * (1 - np.cos(w * td))
            sdd[down] = -0.5 * v * w * np.sin(w * td)
        s[mid] = 0.5 * v * tr + v * (t[mid] - tr)
        sd[mid] = v
        sdd[mid] = 0.0
        return s, sd, sdd
