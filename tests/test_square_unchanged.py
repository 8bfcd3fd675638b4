"""The speed work changed no physics: the ABB square equals the run saved before it.

tests/data/square_abb_before.npz holds the encoder angles and the commanded torques of
`cornerlab square --controller abb` taken before the systems were rewritten (robot
friction as a SymbolicVectorSystem, the axis computer, reference player and camera
vectorized and moved to module-level classes), and the camera's measurements (its noise
stream re-seeded fast, the same draws). Tolerances: 1e-9 rad at the encoders, 1e-6 N m
in torque, 1e-12 m at the camera (the rewrite reorders no arithmetic of the laws; what
may differ is rounding in the last bits).

On another processor the last bits differ too (Drake and numpy choose vector kernels by
processor), and the encoders' rounding to whole counts turns a last-bit difference at a
count's boundary into one count, which the loop then carries on. Measured on 2026-12-22
on an AMD EPYC (the file was made on another machine): identical to the bit up to sample
2173 of 2441, there joint 3 one count (0.4 µrad) apart, then eight more single counts,
torques within 4e-3 N m, the camera within 3e-8 m. So the run must equal the file within
the tolerances above up to the first encoder reading that differs (the camera within
1e-12 m over the first 3 s, 1e-9 m up to there); that reading and every later differing
one must be one count apart, and the rest of the run close.
"""

from pathlib import Path

import numpy as np

from cornerlab.diagrams.square import SquareStudyConfig, simulate_square
from cornerlab.models.robot_params import load_robot

BEFORE = Path(__file__).parent / "data" / "square_abb_before.npz"


def test_abb_square_equals_the_run_before_the_speed_work():
    before = np.load(BEFORE)
    config = SquareStudyConfig()
    *_, result = simulate_square(config, progress=False)
    assert result.complete, result.stop_reason
    axis = result.axis
    t = axis["t"]
    q = np.column_stack([axis[f"q_{i}"] for i in range(1, 7)])
    tau = np.column_stack([axis[f"tau_{i}"] for i in range(1, 7)])
    camera = np.column_stack([result.camera[a] for a in "xyz"])
    assert t.shape == before["t"].shape
    assert np.allclose(t, before["t"], rtol=0, atol=1e-12)
    # The run moves: a comparison of two resting robots would prove nothing.
    assert np.ptp(before["q"], axis=0).max() > 0.05

    counts = config.station.axis.encoder_counts_per_rev
    count = 2 * np.pi / (counts * np.array([j.gear_ratio for j in load_robot("irb1600").joints]))
    dq = q - before["q"]
    apart = np.abs(dq) > 1e-9
    first = int(np.flatnonzero(apart.any(axis=1))[0]) if apart.any() else len(t)
    assert np.max(np.abs(dq[:first])) <= 1e-9
    assert np.max(np.abs(tau[:first] - before["tau"][:first])) <= 1e-6
    # The camera sees the plant's state, which no rounding to counts holds equal: a
    # last-bit difference grows there slowly (measured: 1e-15 m at 0.9 s, 1e-13 m at
    # 3.7 s, 3e-10 m just before the first flip).
    cam_t, cam_dev = result.camera["t"], np.abs(camera - before["camera_xyz"])
    assert np.nanmax(cam_dev[cam_t < 3.0]) <= 1e-12
    assert np.nanmax(cam_dev[cam_t < (t[first] if first < len(t) else np.inf)]) <= 1e-9
    if first == len(t):
        return  # the processor that made the file: equal throughout
    # A rounding flip, not a change of the laws: far into the run, and whole counts.
    assert first > 0.5 * len(t), f"the run left the file at sample {first} of {len(t)}"
    np.testing.assert_allclose(np.abs(dq[apart]), np.broadcast_to(count, dq.shape)[apart],
                               rtol=1e-6, err_msg="an encoder differs by other than one count")
    assert apart.sum() <= 0.01 * dq.size
    assert np.max(np.abs(tau - before["tau"])) <= 0.05  # N m: the loop absorbs a count
    assert np.nanmax(cam_dev) <= 1e-6  # m
