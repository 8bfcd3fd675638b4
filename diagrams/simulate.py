"""Simulate an experiment in Drake's Simulator with ExtCtrl's safety stops; its logs as columns.

The safety monitor plays the part of ExtCtrl's "too large step" guard and the joint
limit pins (thesis secs 2.1, 2.3): it stops the simulation when a joint leaves its
Table 2.2 range or the tracking error grows past `max_tracking_error` (what unstable
gains do). It is a system of the experiment diagram (`SafetyMonitor`, added by
`add_safety_monitor`) whose periodic publish event checks once per axis-computer sample
and only compares; the reason is written only when it stops. A stopped run is still written,
marked `complete: false` with the reason.

The loggers' records become run columns here, in one place (`_axis_columns`,
`_camera_columns`, `_true_state_columns`, `_reference_logs`).
"""

import dataclasses as dc
import time

import numpy as np
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from cornerlab.systems.axis_computer import LOG_FIELDS


@dc.dataclass
class SafetyLimits:
    max_tracking_error: float = 0.05  # rad, |q_ref - q| on any joint
    position_margin: float = 0.0  # rad inside Table 2.2's limits


@dc.dataclass
class SimulationResult:
    axis: dict  # column -> array (t, q_ref_i, qd_ref_i, tau_ff_i, q_i, qd_hat_i, tau_i)
    camera: dict  # t, x, y, z (NaN where the LEDs were lost)
    true_state: dict | None  # t, q_true_i, v_true_i (the robot's real state, sim only)
    complete: bool
    stop_reason: str
    sim_seconds: float
    wall_seconds: float
    # The reference source's logged ports: port -> (times, data (size, N)), the last
    # record of each sample time.
    reference_log: dict = dc.field(default_factory=dict)


def simulate(experiment, duration, q0, tau_ff0, *, safety: SafetyLimits | None = None,
             progress=True, description="simulating") -> SimulationResult:
    """Simulate `experiment` (diagrams/experiment.Experiment) for `duration` s from rest at
    q0, the drive settled on tau_ff0 (station.initial_robot_state; a reference source with
    an `initialize(context, q0, tau_ff0)` method, like the orbital controller, is settled
    there too)."""
    from pydrake.systems.analysis import Simulator

    from cornerlab.diagrams.station import initial_robot_state

    station = experiment.station
    simulator = Simulator(experiment.diagram)
    context = simulator.get_mutable_context()
    initial_robot_state(station, context, q0, tau_ff0)
    source = experiment.reference_source
    if hasattr(source, "initialize"):
        source.initialize(source.GetMyMutableContextFromRoot(context), q0, tau_ff0)
    monitor = experiment.safety_monitor
    monitor.set_limits(monitor.GetMyMutableContextFromRoot(context), safety or SafetyLimits())
    wall0 = time.perf_counter()
    simulator.Initialize()
    bar = _progress(duration, progress, description)
    step = 0.25
    t = 0.0
    reason = ""
    while t < duration - 1e-12 and not reason:
        t_next = min(duration, t + step)
        status = simulator.AdvanceTo(t_next)
        if status.reason() == status.ReturnReason.kReachedTerminationCondition:
            reason = status.message()
        t_reached = context.get_time()
        if bar is not None:
            bar.update(t_reached - t)
        t = t_reached
        if t < t_next - 1e-12:
            break
    if bar is not None:
        bar.close()
    wall = time.perf_counter() - wall0
    loggers = experiment.loggers
    n = station.robot.nq
    true_state = None
    if loggers.true_state is not None:
        true_state = _true_state_columns(loggers.true_state.FindLog(context), n)
    reference_log = {}
    if loggers.reference_source is not None:
        reference_log = _reference_logs(loggers.reference_source.FindLog(context),
                                        loggers.reference_ports)
    return SimulationResult(axis=_axis_columns(loggers.axis.FindLog(context), n),
                            camera=_camera_columns(loggers.camera.FindLog(context)),
                            true_state=true_state, complete=not reason,
                            stop_reason=reason, sim_seconds=float(context.get_time()),
                            wall_seconds=wall, reference_log=reference_log)


class SafetyMonitor(LeafSystem):
    """ExtCtrl's guard as a system of the experiment diagram: a periodic publish event at
    the axis-computer sample rate (nothing runs at the plant's steps) compares the joint
    positions with the ranges and the tracking error |q_ref - q| with its bound (a NaN
    fails both) and returns EventStatus.ReachedTermination when one fails; the reason
    is written only then.

    Inputs: robot_state (the plant's [q, v]) and axis_log (the axis computer's log port,
    whose first n entries are the q_ref it received). The bounds
    are a numeric parameter of the Context (`set_limits`): [lower (n), upper (n),
    max_tracking_error].
    """

    def __init__(self, position_limits, period):
        super().__init__()
        limits = np.asarray(position_limits, float)
        n = limits.shape[0]
        self.n = n
        self._range = limits.copy()
        self.robot_state = self.DeclareVectorInputPort("robot_state", 2 * n)
        self.axis_log = self.DeclareVectorInputPort("axis_log", len(LOG_FIELDS) * n)
        self._bounds_index = self.DeclareNumericParameter(BasicVector(np.r_[
            limits[:, 0], limits[:, 1], SafetyLimits().max_tracking_error]))
        self.DeclarePeriodicPublishEvent(period, 0.0, self._check)

    def set_limits(self, context, safety: SafetyLimits):
        """Write `safety`'s bounds (Table 2.2's ranges less its margin) into `context`."""
        context.get_mutable_numeric_parameter(self._bounds_index).SetFromVector(np.r_[
            self._range[:, 0] + safety.position_margin,
            self._range[:, 1] - safety.position_margin, safety.max_tracking_error])

    def _check(self, context):
        n = self.n
        q = self.robot_state.Eval(context)[:n]
        q_ref = self.axis_log.Eval(context)[:n]
        bounds = context.get_numeric_parameter(self._bounds_index).get_value()
        lower, upper, max_error = bounds[:n], bounds[n:2 * n], bounds[2 * n]
        error = np.abs(q_ref - q)
        ok = q >= lower
        ok &= q <= upper
        ok &= error <= max_error
        if _all(ok):
            return EventStatus.Succeeded()
        reason = _stop_reason(context.get_time(), q, error, lower, upper, max_error)
        return EventStatus.ReachedTermination(self, reason)


_all = np.logical_and.reduce  # ndarray.all without its Python wrapper


def add_safety_monitor(builder, station, station_system, check_every=1):
    """Add the experiment's SafetyMonitor to `builder`, reading `station_system`'s
    robot_state and axis_log outputs, every `check_every` axis-computer samples."""
    if not (isinstance(check_every, int) and check_every >= 1):
        raise ValueError(f"safety check_every must be a whole number of samples >= 1, "
                         f"got {check_every!r}")
    joints = station.robot.params.joints
    monitor = builder.AddNamedSystem("safety_monitor", SafetyMonitor(
        [j.position_limits for j in joints], check_every * station.axis_config.period))
    builder.Connect(station_system.GetOutputPort("robot_state"), monitor.robot_state)
    builder.Connect(station_system.GetOutputPort("axis_log"), monitor.axis_log)
    return monitor


def _stop_reason(t, q, error, lower, upper, max_error):
    if not np.all(np.isfinite(q)):
        return f"non-finite robot state at t = {t:.4f} s"
    out = np.flatnonzero((q < lower) | (q > upper))
    if out.size:
        i = out[0]
        return (f"joint {i + 1} at {q[i]:.4f} rad left its range "
                f"[{lower[i]:.4f}, {upper[i]:.4f}] at t = {t:.4f} s (safety stop)")
    i = int(np.nanargmax(error))
    return (f"joint {i + 1} tracking error {error[i]:.4f} rad exceeds "
            f"{max_error} rad at t = {t:.4f} s: unstable gains or a blocked "
            "joint (safety stop)")


def _progress(duration, enabled, description):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=duration, desc=description, unit="sim s", leave=False,
                bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.2f}/{total:.2f} sim s "
                           "[{elapsed}<{remaining}]")


def _last_per_time(log):
    times, data = log.sample_times(), log.data()
    keep = np.r_[np.diff(times) > 0, True]  # the last record of each time
    return times[keep], data[:, keep]


def _sampled_log(log):
    """(t_k, values of sample k) from a logger of a discrete system's state output.

    Drake dispatches a publish due at t_k at the end of the step that reaches t_k,
    before the discrete updates at t_k: the record stamped t_{k+1} holds what the
    update at t_k computed. Shift by one so row k is sample k, stamped t_k.
    """
    times, data = _last_per_time(log)
    return times[:-1].copy(), data[:, 1:]


def _axis_columns(log, n):
    """The axis computer's log port -> run columns: row k is what the axis computer
    received and measured at t_k and the torque it commanded then."""
    times, data = _sampled_log(log)
    columns = {"t": times}
    for b, field in enumerate(LOG_FIELDS):
        for i in range(n):
            columns[f"{field}_{i + 1}"] = data[b * n + i].copy()
    return columns


def _camera_columns(log):
    times, data = _sampled_log(log)
    visible = data[3] > 0.5
    cols = {"t": times.copy()}
    for i, axis in enumerate("xyz"):
        cols[axis] = np.where(visible, data[i], np.nan)
    return cols


def _true_state_columns(log, n):
    # The plant's state record at t_k is its state at t_k (no shift needed).
    data = log.data()
    columns = {"t": log.sample_times().copy()}
    for i in range(n):
        columns[f"q_true_{i + 1}"] = data[i].copy()
        columns[f"v_true_{i + 1}"] = data[n + i].copy()
    return columns


def _reference_logs(log, rows: dict):
    times, data = _last_per_time(log)
    return {port: (times.copy(), data[block].copy()) for port, block in rows.items()}
