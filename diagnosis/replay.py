"""Replay a measured run through a model: what would this model have measured?

The replay diagram is the station with the model as the robot and the run's own
logged references, feedforward and gains played into the axis computer (what ExtCtrl
sent), camera noise off. It produces the run's signals: encoder position, torque
command and camera position. The residual channels are measured minus replayed.
"""

import dataclasses as dc
import math

import numpy as np

CHANNELS = ("encoder", "torque", "camera", "link")
# The replay's plant step: the station's (StationConfig.plant_time_step, 1.008 ms: a quarter
# of the IRB 1600's 4.032 ms controller period), or the controller period itself when that
# is shorter. The step resolves the arm's mechanics; the drive keeps its own period. An
# imported KR300 run's drive steps at 0.8 ms, so its replay steps at 0.8 ms too (a heavier,
# slower arm than the IRB 1600, on a finer step). Until 2026-12-22 it took four 0.2 ms
# steps per drive period, which cost 2.2x the CPU per replay (4.4 s against 2.0 s for run
# A, one-off); tests/test_replay_plant_step.py bounds what the step changes.
def plant_steps_per_period(controller_period: float, max_step: float | None = None) -> int:
    """The fewest whole plant steps per controller period with a step <= max_step (default
    the station's plant step: 4 at the IRB 1600's 4.032 ms, 1 at the KR300's 0.8 ms)."""
    if max_step is None:
        from cornerlab.diagrams.station import StationConfig

        max_step = StationConfig().plant_time_step
    return max(1, math.ceil(controller_period / max_step - 1e-9))


# A replay's safety monitor is a runaway guard (unstable logged gains, an extended model
# that diverges), not ExtCtrl's: checked every 8th controller sample it stops a runaway
# within 32 ms on the IRB 1600, and a replay that completes is the same to the bit (the
# monitor only reads). Its check and event cost about as much as the axis computer's.
SAFETY_CHECK_EVERY = 8


@dc.dataclass
class ReplayDiagram:
    experiment: object  # diagrams.experiment.Experiment: the replay diagram and its loggers
    duration: float  # s simulated: the run's, and half a controller period (build_replay)
    q0: np.ndarray  # the first logged reference: the robot starts at rest there
    tau_ff0: np.ndarray  # the first feedforward: the drive starts settled on it
    oversampling: int  # controller samples per logged sample


@dc.dataclass
class Replay:
    t: np.ndarray
    q: np.ndarray  # (N, n) encoder
    tau: np.ndarray
    camera_t: np.ndarray
    camera_xyz: np.ndarray
    q_link: np.ndarray  # the model's link positions (true state), (N, n)
    complete: bool
    stop_reason: str


def build_replay(run, model, *, station_config=None) -> ReplayDiagram:
    """The diagram `replay_run` simulates: `model` (RobotParams, possibly extended) driven
    by the run's logs (also what `cornerlab render replay` draws).

    The drive is the run's (diagnosis/drive_settings.py): its gains, and for an imported
    run its own period (the logged references are interpolated linearly to it and the
    replayed signals taken at the log's samples), delays, integral, position-loop
    encoders, and, when its logged feedforward is relative to the start, the model's
    resting torque at the first sample held on top of it.
    """
    from cornerlab.diagnosis.drive_settings import drive_settings, holding_torque
    from cornerlab.diagrams.experiment import build_experiment, player
    from cornerlab.diagrams.station import StationConfig

    config = station_config or StationConfig()
    settings = drive_settings(run, base=config.axis)
    config.camera.noise_sigma_per_axis = 0.0
    config.camera.occlusion_probability = 0.0
    config.axis = settings.axis
    period = settings.controller_period
    config.plant_time_step = period / plant_steps_per_period(period, config.plant_time_step)
    # The replayed camera samples with the axis computer (then interpolated to the run's
    # camera times): noise-free, it is just the model's tool point. A run without a
    # camera (an imported KR300 recording) needs no tool point: one sample per replay.
    duration = float(run.t[-1] - run.t[0]) + run.meta.period
    config.camera.sample_period = period * (1 if run.camera is not None
                                            else int(np.ceil(duration / period)))
    q_ref, qd_ref, tau_ff = run.matrix("q_ref"), run.matrix("qd_ref"), run.matrix("tau_ff")
    scheduled = {g: run.matrix(g) for g in ("kp", "kv", "ki") if run.matrix(g) is not None}
    if settings.feedforward_relative_to_start:
        # The drive kept the torque that held the robot before the run: for the model,
        # its own resting torque at the start.
        tau_ff = tau_ff + (holding_torque(model, q_ref[0]) - tau_ff[0])
    k = settings.oversampling
    if k > 1:
        q_ref, qd_ref, tau_ff = (_upsample(x, k) for x in (q_ref, qd_ref, tau_ff))
        # Gains are held, not interpolated, between the log's samples.
        scheduled = {g: np.repeat(v, k, axis=0)[:len(q_ref)] for g, v in scheduled.items()}

    # Gains scheduled while running (an orbital-controller run) are played too.
    experiment = build_experiment(
        model, player(period, q_ref, qd_ref, tau_ff, gains=scheduled, name="replay"), config,
        name="replay", safety_check_every=SAFETY_CHECK_EVERY)
    # The log's record of the last sample is published one controller period after it
    # (diagrams/simulate._sampled_log), at `duration` itself; rounding in the run's times
    # put that publish past the end in a quarter of a sweep's runs, which were replayed a
    # sample short (and lost their encoder channel). Half a period more keeps it inside
    # and publishes nothing else.
    return ReplayDiagram(experiment, duration + 0.5 * period, q_ref[0], tau_ff[0], k)


def replay_run(run, model, *, progress=False, station_config=None):
    """Simulate `model` driven by the run's logs (`build_replay`) and take the replayed
    signals at the log's samples."""
    from cornerlab.diagrams.simulate import SafetyLimits, simulate

    setup = build_replay(run, model, station_config=station_config)
    k = setup.oversampling
    result = simulate(setup.experiment, setup.duration, setup.q0, setup.tau_ff0,
                      safety=SafetyLimits(max_tracking_error=0.5), progress=progress,
                      description="replay")
    n = run.num_joints
    rows = np.arange(0, len(result.axis["t"]), k)[:len(run.t)]  # the log's samples
    t = result.axis["t"][rows]
    q = np.column_stack([result.axis[f"q_{i + 1}"][rows] for i in range(n)])
    tau = np.column_stack([result.axis[f"tau_{i + 1}"][rows] for i in range(n)])
    # The link encoders see the links: the plant's joint coordinate plus the motor
    # encoder's zero error, read when the motor encoders are. A discrete update at t_k
    # reads the plant's state after the plant's own step at t_k, x(t_k + h), while the
    # state logger's record at t_k is x(t_k) (tests/test_replay_plant_step.py): so the
    # links are taken at t + h, else they lag the encoders by one plant step.
    h = setup.experiment.station.plant.time_step()
    link = np.column_stack([np.interp(t + h, result.true_state["t"],
                                      result.true_state[f"q_true_{i + 1}"])
                            + model.joints[i].zero_offset for i in range(n)])
    cam = result.camera
    return Replay(t=t, q=q, tau=tau, camera_t=cam["t"],
                  camera_xyz=np.column_stack([cam["x"], cam["y"], cam["z"]]), q_link=link,
                  complete=result.complete, stop_reason=result.stop_reason)


def _upsample(table, k):
    """Rows at k times the rate, linear between the logged samples (the last held)."""
    n_rows = len(table)
    fine = np.arange((n_rows - 1) * k + 1) / k
    return np.column_stack([np.interp(fine, np.arange(n_rows), table[:, i])
                            for i in range(table.shape[1])])


@dc.dataclass
class Residuals:
    """Measured minus replayed, per channel, with the held-out masks."""

    t: np.ndarray
    encoder: np.ndarray  # (N, n) rad
    torque: np.ndarray  # (N, n) N m
    camera_t: np.ndarray | None
    camera: np.ndarray | None  # (M, 3) m
    link: np.ndarray | None  # (N, n) rad, where link encoders exist
    holdout: np.ndarray  # (N,) bool
    camera_holdout: np.ndarray | None


def residuals(signals, replay: Replay) -> Residuals:
    k = min(len(signals.t), len(replay.t))
    enc = signals.q[:k] - replay.q[:k]
    tau = signals.tau[:k] - replay.tau[:k]
    cam_t = cam = cam_hold = None
    if signals.camera_xyz is not None and len(signals.camera_t):
        cam_t = signals.camera_t
        predicted = np.column_stack([np.interp(cam_t, replay.camera_t, replay.camera_xyz[:, i])
                                     for i in range(3)])
        cam = signals.camera_xyz - predicted
        cam_hold = ~signals.camera_fit
    link = None
    if signals.q_link is not None:
        link = signals.q_link[:k] - replay.q_link[:k]
    return Residuals(t=signals.t[:k], encoder=enc, torque=tau, camera_t=cam_t, camera=cam,
                     link=link, holdout=~signals.fit[:k], camera_holdout=cam_hold)


def channel_rms(res: Residuals, which="holdout") -> dict:
    """RMS per channel over the held-out (or fitting, or all) samples.

    encoder and link: RMS over joints and samples (rad); torque: N m; camera: RMS of the
    3-D distance (m).
    """
    def pick(mask):
        if which == "all":
            return np.ones_like(mask, bool)
        return mask if which == "holdout" else ~mask

    out = {}
    m = pick(res.holdout)
    out["encoder"] = float(np.sqrt(np.nanmean(res.encoder[m] ** 2)))
    out["torque"] = float(np.sqrt(np.nanmean(res.torque[m] ** 2)))
    if res.camera is not None:
        mc = pick(res.camera_holdout)
        out["camera"] = float(np.sqrt(np.nanmean(np.sum(res.camera[mc] ** 2, axis=1))))
    if res.link is not None:
        cols = np.isfinite(res.link).any(axis=0)
        out["link"] = float(np.sqrt(np.nanmean(res.link[m][:, cols] ** 2)))
    return out


def joint_rms(res: Residuals) -> dict:
    """RMS per joint over all samples: {"encoder": [rad]*n, "torque": [N m]*n,
    "link": [rad or NaN]*n} (the per-axis view of channel_rms)."""
    out = {"encoder": np.sqrt(np.mean(res.encoder ** 2, axis=0)).tolist(),
           "torque": np.sqrt(np.mean(res.torque ** 2, axis=0)).tolist()}
    if res.link is not None:
        finite = np.isfinite(res.link).any(axis=0)
        out["link"] = [float(np.sqrt(np.nanmean(res.link[:, j] ** 2))) if finite[j]
                       else float("nan") for j in range(res.link.shape[1])]
    return out


def combine_rms(per_run: list[dict]) -> dict:
    """Pool the per-run RMS values (mean square over runs)."""
    keys = set().union(*per_run) if per_run else set()
    return {k: float(np.sqrt(np.mean([r[k] ** 2 for r in per_run if k in r]))) for k in keys}


def rms_improvement(extended: dict, nominal: dict, floor: float = 0.0) -> dict:
    """The gain of a model over the nominal one, per channel: 1 - RMS(extended) /
    RMS(nominal) (None where the nominal RMS is not above `floor`). Not a controller gain."""
    return {k: (float(1.0 - extended[k] / v) if k in extended and v > floor else None)
            for k, v in nominal.items()}
