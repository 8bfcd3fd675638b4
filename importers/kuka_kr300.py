"""A recorded KUKA KR300 R2500 ultra SE run (.mat) -> the measured-run format.

The recordings (dataset ../shared/datasets/kuka_kr300/, source
JonasWeigand/Robot_Identification, MIT licence) are MATLAB v5 files with the drive's
signals sampled every 4 ms. What the fields are, established from the data (the
numbers are checked in tests/test_kuka_kr300.py):

  rec.ref_pos_deg        the link-side position reference, deg, relative to the start pose
                         (it is the source's ref_kin.phi_r_all and, every 5th sample, the
                         0.8 ms table the drives were sent, to 1e-8 rad);
  rec.ref_vel_simple_*   its central difference, deg/s (exactly np.gradient of ref_pos);
  rec.act_pos_mot_deg    motor encoder / gear ratio (joint side), deg, relative;
  rec.act_vel_mot_*      the motor velocity: the 4 ms backward difference of act_pos_mot
                         to 0.6-2 mrad/s RMS (under 1 % of its own RMS): the drive's qd_hat;
  rec.act_pos_se_deg     secondary (link-side) encoders, axes 1-3 (zeros on 4-6);
  rec.error_pos_deg      ref minus the SECONDARY encoder on axes 1-3 (exactly; minus the
                         motor encoder on 4-6): the drives' own following error is taken
                         on the link, so their position loop closes on the link encoders;
  rec.act_torque_abs_nm  motor torque, N m, motor side; joint side = N x it, same sign
                         (the model's gravity torques of axes 2, 3, 5 and the gears'
                         deflection motor - link have the sign of this torque);
  tau_ff_all             the feedforward sent (motor side N m, = the drives' tau_flat
                         table), relative to the start: it begins at 0, the static torque
                         that held the robot before the run is not in it.

Conversion: radians, joint side; q = recorded + the start pose qs = [0, -90, 90, 0, 0, 0]
deg (the source's "relative to global coordinates", KUKA's home), so q is the KR300
model's axis angle (models/kr300.yaml); torques times the gear ratio N (para.u). Extra
columns: q_link_1..6 (link encoders, NaN on 4-6), qd_hat_1..6 (the logged motor velocity),
tau_rel_1..6 (the second torque channel act_torque_rel_nm times N; its meaning is not
established). The drive settings the replay needs go into run.yaml (gains, and `extra`
keys read by diagnosis/drive_settings.py). The input file is only read.
"""

import hashlib
import json
import math
from pathlib import Path

import numpy as np

# KUKA's home pose, where each recorded run starts (the source adds it to the recorded
# angles before evaluating its model: robot_dynamics.m, "relative to global coordinates").
START_POSE = (0.0, -math.pi / 2, math.pi / 2, 0.0, 0.0, 0.0)
LINK_ENCODER_AXES = (1, 2, 3)  # axes with secondary encoders
DRIVE_PERIOD = 0.0008  # s: the drives' reference table period (the runs' "08ms")
NUM_AXES = 6

_REC_FIELDS = ("time_cont", "ref_pos_deg", "ref_vel_simple_deg_per_s", "act_pos_mot_deg",
               "act_vel_mot_deg_per_s", "act_pos_se_deg", "act_torque_abs_nm",
               "act_torque_rel_nm")
_PARA_FIELDS = ("u", "K_pos", "K_vel", "k_T")


def kuka_gains(para):
    """The drive law's gains in the axis computer's Table 2.1 units (systems/axis_computer).

    The source's simulation law (ident_functions/nonlinear_differential_model.m) is
        tau_m = tau_ff + K_vel_eff (qd_ref - qd) + K_pos_eff (q_ref - q)     (motor N m)
    with K_vel_eff = u K_vel k_T / (2 pi sqrt 2) and K_pos_eff = K_pos 180/pi
    (Robot_reference_dynamics.m). That is eq 6.2 with Ki = 0:
        kv = K_vel_eff            [N m per rad/s joint = joint N m per rad/s motor], Kv' = N kv
        kp = K_pos_eff / K_vel_eff  [1/s]  (0.50-0.55 on axes 1-3, 8-13 on axes 4-6)
    The data support kp on axes 1-3: the logged motor velocity is 1.01 qd_ref +
    (0.2-0.8 /s) (q_ref - q), not the 10 /s a cascade with K_pos = 10 would enforce.
    """
    u, k_pos, k_vel, k_t = (np.asarray(getattr(para, f), float).reshape(-1)
                            for f in _PARA_FIELDS)
    kv = u * k_vel * k_t / (2.0 * math.pi * math.sqrt(2.0))
    kp = k_pos * 180.0 / math.pi / kv
    return {"kp": kp.tolist(), "kv": kv.tolist(), "ki": [0.0] * len(kv)}


def resolve_mat_file(mat_dir_or_file) -> Path:
    """A recorded run's data.mat from its folder or the file itself; a relative path that
    does not exist is looked up under $CORNERLAB_KUKA_DATA (so `A` names run A there)."""
    import os

    p = Path(mat_dir_or_file)
    data = os.environ.get("CORNERLAB_KUKA_DATA")
    if not p.exists() and not p.is_absolute() and data:
        p = Path(data) / p
    if p.is_dir():
        mats = sorted(p.glob("*.mat"))
        if len(mats) != 1:
            raise ValueError(f"{p}: expected one .mat file in the run folder, found "
                             f"{len(mats)} ({', '.join(m.name for m in mats) or 'none'})")
        return mats[0]
    if not p.is_file():
        raise FileNotFoundError(f"{p}: no such .mat file or run folder")
    return p


def read_kuka_mat(path):
    """Load and check the fields the importer needs; ValueError names the field."""
    import scipy.io

    path = Path(path)
    try:
        mat = scipy.io.loadmat(str(path), squeeze_me=True, struct_as_record=False)
    except Exception as e:  # scipy raises several types for a file that is not MAT v5
        raise ValueError(f"{path}: not a readable MATLAB .mat file ({e})") from None
    for key in ("rec", "para", "tau_ff_all"):
        if key not in mat:
            raise ValueError(f"{path}: no variable {key!r} (a KR300 recording has rec, para, "
                             "tau_ff_all)")
    rec, para = mat["rec"], mat["para"]
    for f in _REC_FIELDS:
        if not hasattr(rec, f):
            raise ValueError(f"{path}: rec has no field {f!r}")
    for f in _PARA_FIELDS:
        if not hasattr(para, f):
            raise ValueError(f"{path}: para has no field {f!r}")
    t = np.asarray(rec.time_cont, float).reshape(-1)
    n = t.size
    if n < 10:
        raise ValueError(f"{path}: rec.time_cont has {n} samples, need at least 10")
    signals = {}
    for f in _REC_FIELDS[1:] + ("tau_ff_all",):
        x = np.asarray(mat["tau_ff_all"] if f == "tau_ff_all" else getattr(rec, f), float)
        if x.shape != (NUM_AXES, n):
            raise ValueError(f"{path}: {f} has shape {x.shape}, expected ({NUM_AXES}, {n})")
        bad = np.argwhere(~np.isfinite(x))
        if bad.size:
            axis, k = bad[0]
            raise ValueError(f"{path}: {f} axis {axis + 1} sample {k + 1} is {x[axis, k]}")
        signals[f] = x
    for f in _PARA_FIELDS:
        v = np.asarray(getattr(para, f), float).reshape(-1)
        if v.shape != (NUM_AXES,) or not np.all(np.isfinite(v)) or np.any(v <= 0):
            raise ValueError(f"{path}: para.{f} must be {NUM_AXES} positive numbers, got {v}")
    steps = np.diff(t)
    if not np.all(steps > 0):
        k = int(np.flatnonzero(~(steps > 0))[0]) + 1
        raise ValueError(f"{path}: rec.time_cont not increasing at sample {k + 1}")
    return mat, t, signals


def import_kuka_run(mat_dir_or_file, out_run_dir, *, overwrite=False) -> Path:
    """Convert one recorded KR300 run to a run folder; returns the folder's path."""
    from cornerlab.runs.run_format import Run, RunMeta, axis_from_matrices, write_run

    src = resolve_mat_file(mat_dir_or_file)
    mat, t, s = read_kuka_mat(src)
    para = mat["para"]
    u = np.asarray(para.u, float).reshape(-1)
    # The recorded clock is single precision (0.003999999899 s steps): the nominal period.
    period = float(np.round(np.median(np.diff(t)), 9))
    dt = getattr(mat.get("time_data"), "dt", None)
    if dt is not None and abs(float(dt) - period) > 1e-3 * period:
        raise ValueError(f"{src}: time_data.dt = {float(dt)} s but rec.time_cont steps by "
                         f"{period} s")
    deg = math.pi / 180.0
    q0 = np.asarray(START_POSE)
    link = s["act_pos_se_deg"].T * deg + q0
    no_link = [j for j in range(NUM_AXES) if j + 1 not in LINK_ENCODER_AXES]
    link[:, no_link] = np.nan  # the recordings hold zeros there: no encoder
    channels = {
        "q_ref": s["ref_pos_deg"].T * deg + q0,
        "qd_ref": s["ref_vel_simple_deg_per_s"].T * deg,
        "tau_ff": s["tau_ff_all"].T * u,
        "q": s["act_pos_mot_deg"].T * deg + q0,
        "tau": s["act_torque_abs_nm"].T * u,
        "q_link": link,
        "qd_hat": s["act_vel_mot_deg_per_s"].T * deg,
        "tau_rel": s["act_torque_rel_nm"].T * u,
    }
    axis = axis_from_matrices(t - t[0], channels)
    gains = kuka_gains(para)
    meta = RunMeta(
        robot="KUKA KR300 R2500 ultra SE", robot_model="kr300", period=period,
        experiment=str(mat.get("traj_name", "")), num_joints=NUM_AXES,
        controller="KUKA drives: P velocity loop with position gain and torque feedforward "
                   "(eq 6.2 with Ki = 0), position loop on the link encoders of axes 1-3",
        gains=gains,
        gain_units="Table 2.1 units of systems/axis_computer.py: kp 1/s, kv joint N m per "
                   "motor rad/s (Kv' = N kv joint side), ki 0; from para.K_pos, K_vel, k_T, "
                   "u as the source's simulation law (kv = u K_vel k_T / (2 pi sqrt 2), "
                   "kp = K_pos 180/pi / kv)",
        notes=_notes(src),
        extra=_extra(src, para, period),
    )
    out = Path(out_run_dir)
    write_run(Run(meta, axis), out, overwrite=overwrite)
    return out


def _notes(src) -> str:
    return (
        f"Imported from {src.name} (KUKA KR300 R2500 ultra SE, 200 kg payload; source "
        "JonasWeigand/Robot_Identification, MIT licence, Copyright (c) 2021 Jonas Weigand). "
        "Converted: degrees -> rad; the start pose qs = [0, -90, 90, 0, 0, 0] deg added to "
        "every angle (the recordings are relative to it); torques (motor side) times the "
        "gear ratio para.u -> joint side, sign kept. q = motor encoder (rec.act_pos_mot_deg), "
        "q_link = secondary encoders (axes 1-3, NaN on 4-6), tau = rec.act_torque_abs_nm, "
        "tau_rel = rec.act_torque_rel_nm (meaning not established), tau_ff = tau_ff_all "
        "(relative to the start), qd_ref = rec.ref_vel_simple_deg_per_s, qd_hat = "
        "rec.act_vel_mot_deg_per_s (~ the 4 ms backward difference of q).")


def _extra(src, para, period) -> dict:
    """Drive settings for the replay (diagnosis/drive_settings.py) and the source's own
    parameters (para), kept for comparison with what the diagnosis finds."""
    digest = hashlib.sha256(Path(src).read_bytes()).hexdigest()
    extra = {
        "source_file": Path(src).name,
        "source_sha256": digest,
        "start_pose_rad": " ".join(repr(v) for v in START_POSE),
        # Drive settings (diagnosis/drive_settings.py):
        "controller_period": repr(DRIVE_PERIOD),
        "reference_delay_samples": "0",
        "computation_delay_samples": "1",
        "encoder_counts_per_rev": "0",
        "hidden_ki": " ".join(["0.0"] * NUM_AXES),
        "link_position_feedback": " ".join(str(j) for j in LINK_ENCODER_AXES),
        "feedforward_relative_to_start": "true",
    }
    for field in ("u", "J_mr", "c_rad_ff", "q_back", "f_coul", "f_vis", "f_asym", "f_a", "f_b",
                  "k_T", "K_pos", "K_vel"):
        if hasattr(para, field):
            values = np.asarray(getattr(para, field), float).reshape(-1)
            extra[f"para_{field}"] = json.dumps([float(v) for v in values])
    return extra
