"""Run a station in Drake's Simulator with ExtCtrl's safety stops, and log it as a run.

The safety monitor plays the part of ExtCtrl's "too large step" guard and the joint
limit pins (thesis secs 2.1, 2.3): it stops the simulation when a joint leaves its
Table 2.2 range or the tracking error grows past `max_tracking_error` (what unstable
gains do). A stopped run is still written, marked `complete: false` with the reason.
"""

import dataclasses as dc
import time

import numpy as np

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


def simulate_station(station, context_setup, duration, *, safety: SafetyLimits | None = None,
                     progress=True, description="simulating"):
    """Simulate `duration` seconds. context_setup(station, root_context) sets the start."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import EventStatus

    safety = safety or SafetyLimits()
    diagram, plant = station.diagram, station.plant
    params = station.robot.params
    lower = np.array([j.position_limits[0] for j in params.joints]) + safety.position_margin
    upper = np.array([j.position_limits[1] for j in params.joints]) - safety.position_margin
    n = station.robot.nq
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    context_setup(station, context)
    plant_context = plant.GetMyContextFromRoot(context)
    axis_context = station.axis_computer.GetMyContextFromRoot(context)
    stop = {"reason": ""}
    check_period = station.config.axis.period
    next_check = [0.0]

    def monitor(root_context):
        # Check once per axis-computer sample, as ExtCtrl does, not every plant step.
        if root_context.get_time() < next_check[0]:
            return EventStatus.Succeeded()
        next_check[0] = root_context.get_time() + 0.999 * check_period
        q = plant.GetPositions(plant_context)
        if not np.all(np.isfinite(q)):
            stop["reason"] = f"non-finite robot state at t = {root_context.get_time():.4f} s"
            return EventStatus.ReachedTermination(diagram, stop["reason"])
        out = np.flatnonzero((q < lower) | (q > upper))
        if out.size:
            i = out[0]
            stop["reason"] = (f"joint {i + 1} at {q[i]:.4f} rad left its range "
                              f"[{lower[i]:.4f}, {upper[i]:.4f}] at t = "
                              f"{root_context.get_time():.4f} s (safety stop)")
            return EventStatus.ReachedTermination(diagram, stop["reason"])
        log = station.axis_computer.log.Eval(axis_context)
        err = np.abs(log[:n] - q)
        if err.max() > safety.max_tracking_error:
            i = int(np.argmax(err))
            stop["reason"] = (f"joint {i + 1} tracking error {err[i]:.4f} rad exceeds "
                              f"{safety.max_tracking_error} rad at t = "
                              f"{root_context.get_time():.4f} s: unstable gains or a "
                              f"blocked joint (safety stop)")
            return EventStatus.ReachedTermination(diagram, stop["reason"])
        return EventStatus.Succeeded()

    simulator.set_monitor(monitor)
    wall0 = time.perf_counter()
    simulator.Initialize()
    bar = _progress(duration, progress, description)
    step = 0.25
    t = 0.0
    while t < duration - 1e-12 and not stop["reason"]:
        t_next = min(duration, t + step)
        simulator.AdvanceTo(t_next)
        t_reached = context.get_time()
        if bar is not None:
            bar.update(t_reached - t)
        t = t_reached
        if t < t_next - 1e-12:
            break
    if bar is not None:
        bar.close()
    wall = time.perf_counter() - wall0
    axis = _axis_columns(station.axis_logger.FindLog(context), n)
    camera = _camera_columns(station.camera_logger.FindLog(context))
    true_state = None
    if station.state_logger is not None:
        log = station.state_logger.FindLog(context)
        data = log.data()
        # The plant's state record at t_k is its state at t_k (no shift needed).
        true_state = {"t": log.sample_times().copy()}
        for i in range(n):
            true_state[f"q_true_{i + 1}"] = data[i].copy()
            true_state[f"v_true_{i + 1}"] = data[n + i].copy()
    return SimulationResult(axis=axis, camera=camera, true_state=true_state,
                            complete=not stop["reason"], stop_reason=stop["reason"],
                            sim_seconds=float(context.get_time()), wall_seconds=wall)


def _progress(duration, enabled, description):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=duration, desc=description, unit="sim s", leave=False,
                bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.2f}/{total:.2f} sim s "
                           "[{elapsed}<{remaining}]")


def _sampled_log(log):
    """(t_k, values of sample k) from a logger of a discrete system's state output.

    Drake dispatches a publish due at t_k at the end of the step that reaches t_k,
    before the discrete updates at t_k: the record stamped t_{k+1} holds what the
    update at t_k computed. Shift by one so row k is sample k, stamped t_k.
    """
    times = log.sample_times()
    data = log.data()
    keep = np.r_[np.diff(times) > 0, True]  # one record per time
    times, data = times[keep], data[:, keep]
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
