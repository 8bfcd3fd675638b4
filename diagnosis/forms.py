"""Catalog forms real robots need beyond the core entries (registered into
diagnosis/catalog.py through its EXTENSION_MODULES):

  tool_point    the tracked tool point sits elsewhere on the flange than the belief says
                (three parameters, flange frame; camera channel): the LED tracker
                mounted a millimetre off, a bent tool;
  dh_twist      a DH twist alpha_j differs from the belief's (camera channel): the axes
                of joints j and j+1 are not as parallel / perpendicular as drawn;
  torque_constant  a drive's torque is k x its command (dynamics channel): a motor's
                torque constant or a current-loop gain differs from the drive's data;
  lost_motion   a gear's play that closes by the direction of motion (camera channel):
                the link trails its motor by half the play (systems/link_play.py).

Both are kinematic: the camera sees the belief's forward kinematics of the encoders
moved by d p_tool / d theta, to first order around the belief, exactly linear for the
tool point (p_tool = p_flange + R_flange t).
"""

import numpy as np

from cornerlab.diagnosis.catalog import (
    INF,
    CameraContext,
    DynamicsContext,
    Entry,
    HiddenEffect,
    Param,
    Signature,
    register,
)

TOOL_POINT_NAMES = ["tx_delta", "ty_delta", "tz_delta"]


# ---------------------------------------------------------------------------------------
# tool point offset
# ---------------------------------------------------------------------------------------
def _tool_point_signatures(ctx: CameraContext):
    from cornerlab.kinematics.forward import dh_frames_batch

    # p_tool = p_flange + R_flange t: d p_tool / d t = R_flange at each camera sample.
    R = np.array(dh_frames_batch(ctx.belief, ctx.q)[-1][:, :3, :3])
    return [Signature(None, list(TOOL_POINT_NAMES), R, _apply_tool_point,
                      lambda p: {n: float(v) for n, v in zip(TOOL_POINT_NAMES, p,
                                                              strict=True)})]


def _apply_tool_point(model, p):
    model.tool.tracked_point = [float(a + b) for a, b in
                                zip(model.tool.tracked_point, p, strict=True)]


def _draw_tool_point(rng, joint=None, magnitude=None):
    """0.5-2 mm along each flange axis, signs drawn."""
    if magnitude is not None:
        return HiddenEffect("tool_point", None, [float(x) for x in magnitude])
    return HiddenEffect("tool_point", None, [float(x) for x in rng.uniform(5e-4, 2e-3, 3)
                                             * rng.choice([-1.0, 1.0], 3)])


def _hide_tool_point(robot, hidden, axis_config):
    _apply_tool_point(robot, hidden.magnitude)


register(Entry(
    name="tool_point", channels=("camera",), shows_in="camera",
    params=tuple(Param(n, "m") for n in ("tx", "ty", "tz")),
    draw=_draw_tool_point, apply_hidden=_hide_tool_point,
    signatures={"camera": _tool_point_signatures}, prior=2.0,
    separated_by=lambda j: "turn joints 4 and 6 at rest (a tool-point offset circles the "
                           "flange axis; a registration shift or a link length does not)",
    text="the tracked tool point is off its believed position on the flange"))


# ---------------------------------------------------------------------------------------
# DH twist (alpha) error
# ---------------------------------------------------------------------------------------
def _twist_signatures(ctx: CameraContext, h=1e-6):
    from cornerlab.diagnosis.channels.camera import tool_points

    out = []
    for j in range(1, ctx.belief.num_joints + 1):
        plus, minus = ctx.belief.copy(), ctx.belief.copy()
        plus.joints[j - 1].alpha += h
        minus.joints[j - 1].alpha -= h
        X = (tool_points(plus, ctx.q) - tool_points(minus, ctx.q)) / (2 * h)
        if not np.any(np.abs(X) > 1e-9):
            continue
        out.append(Signature(j, ["alpha_delta"], X[:, :, None], _apply_twist(j),
                             lambda p: {"alpha_delta": float(p[0])}))
    return out


def _apply_twist(joint):
    def apply(model, p):
        model.joints[joint - 1].alpha += float(p[0])

    return apply


def _draw_twist(rng, joint=None, magnitude=None):
    """0.5-1.5 mrad on joint 2 or 3 (the long links, where a twist moves the tool most).
    With the wrist held (the lab twin's experiments), joint 3's twist turns the wrist as
    joint 4's offset does: an alias group, separated by moving the wrist."""
    j = int(joint) if joint is not None else int(rng.choice([2, 3]))
    m = (float(magnitude) if magnitude is not None
         else float(rng.choice([-1.0, 1.0]) * rng.uniform(5e-4, 1.5e-3)))
    return HiddenEffect("dh_twist", j, m)


def _hide_twist(robot, hidden, axis_config):
    robot.joints[hidden.joint - 1].alpha += float(hidden.magnitude)


register(Entry(
    name="dh_twist", channels=("camera",), shows_in="camera",
    params=(Param("alpha", "rad"),),
    draw=_draw_twist, apply_hidden=_hide_twist, signatures={"camera": _twist_signatures},
    prior=1.0,
    separated_by=lambda j: f"move the joints beyond joint {j} through large angles (a "
                           "twist tilts every later axis; an offset turns about one)",
    text="a DH twist alpha differs from the belief's (joint axes not as drawn)"))


# ---------------------------------------------------------------------------------------
# torque constant
# ---------------------------------------------------------------------------------------
def _torque_constants(model):
    return list(model.effects.torque_constants) or [1.0] * model.num_joints


def _torque_constant_signatures(ctx: DynamicsContext):
    """The joint receives k x command = the model's torque, so the residual (command
    minus model) is (k0/k - 1) x the model's torque: exactly linear in p = 1 - k0/k
    (k0 the belief's constant), k = k0 / (1 - p)."""
    from cornerlab.diagnosis.channels.dynamics import (
        belief_friction,
        belief_static_torque,
        interval_mean,
    )

    model = np.vstack([interval_mean(rigid + belief_friction(ctx.friction_belief, s.qd)
                                     - belief_static_torque(ctx.friction_belief, s.q))
                       for s, rigid in zip(ctx.signals, ctx.nominal_torques, strict=True)])
    k0 = _torque_constants(ctx.friction_belief)
    out = []
    for j in range(ctx.belief.num_joints):
        X = np.zeros((len(model), model.shape[1], 1))
        X[:, j, 0] = -model[:, j]
        if not np.any(X):
            continue
        out.append(Signature(j + 1, ["relative_command_excess"], X, _apply_torque_constant(j),
                             lambda p, k=k0[j]: {"torque_constant": float(k / (1.0 - p[0]))},
                             lower=np.array([-INF]), upper=np.array([1.0 - 1e-3]),
                             bound_words=("torque constant <= 0",)))
    return out


def _apply_torque_constant(j):
    def apply(model, p):
        k = _torque_constants(model)
        k[j] = k[j] / max(1e-3, 1.0 - float(p[0]))
        model.effects.torque_constants = k

    return apply


def _draw_torque_constant(rng, joint=None, magnitude=None):
    """k = 1 +- 5-15 % on joint 1, 2 or 3."""
    j = int(joint) if joint is not None else int(rng.choice([1, 2, 3]))
    k = (float(magnitude) if magnitude is not None
         else 1.0 + float(rng.choice([-1.0, 1.0]) * rng.uniform(0.05, 0.15)))
    return HiddenEffect("torque_constant", j, k)


def _hide_torque_constant(robot, hidden, axis_config):
    k = _torque_constants(robot)
    k[hidden.joint - 1] = float(hidden.magnitude)
    robot.effects.torque_constants = k


register(Entry(
    name="torque_constant", channels=("dynamics",), shows_in="torque",
    params=(Param("torque_constant", "1", 0.0, note="k > 0: joint torque = k x command"),),
    draw=_draw_torque_constant, apply_hidden=_hide_torque_constant,
    signatures={"dynamics": _torque_constant_signatures}, prior=1.0,
    separated_by=lambda j: f"hold joint {j} against a known load (a weight on a lever) at "
                           "rest: friction and inertia drop out, k x command = the load",
    text="a drive's torque is k x its command (torque constant, current-loop gain)"))


# ---------------------------------------------------------------------------------------
# lost motion (a play that closes by the direction of motion)
# ---------------------------------------------------------------------------------------
# The play the direction of motion is read with (rad): the middle of robot reducers'
# 1-3 arcmin lost-motion specification. The signature is exact at this width and a
# linearization around it otherwise (the refinement by replay takes the rest).
DIRECTION_PLAY = 6e-4


def motion_direction(q, width=DIRECTION_PLAY):
    """gap / (width / 2) of the play operator driven by q (one joint's encoder samples):
    +1 after the motor has moved `width` up, -1 after it has moved it down, between
    while the play is crossed."""
    half = 0.5 * width
    gap = np.zeros(len(q))
    for k in range(1, len(q)):
        gap[k] = min(max(gap[k - 1] + (q[k] - q[k - 1]), -half), half)
    return gap / half


def _lost_motion(model):
    return list(model.effects.lost_motion) + [0.0] * (
        model.num_joints - len(model.effects.lost_motion))


def _lost_motion_signatures(ctx: CameraContext):
    out = []
    for j in range(1, min(ctx.belief.num_joints, 3) + 1):
        s = motion_direction(ctx.q[:, j - 1])
        if min(np.mean(s > 0.5), np.mean(s < -0.5)) < 0.05:
            continue  # a joint that moves one way only: an offset in disguise
        current = _lost_motion(ctx.belief)[j - 1]
        # The link trails the motor by half the play: camera = J (-b/2 s).
        out.append(Signature(j, ["lost_motion"], -0.5 * s[:, None, None] * ctx.J[:, :, j - 1:j],
                             _apply_lost_motion(j), lambda p: {"lost_motion": float(p[0])},
                             lower=np.array([-current]), upper=np.array([INF]),
                             bound_words=("lost motion < 0",)))
    return out


def _apply_lost_motion(joint):
    def apply(model, p):
        widths = _lost_motion(model)
        widths[joint - 1] = max(0.0, widths[joint - 1] + float(p[0]))
        model.effects.lost_motion = widths

    return apply


def _draw_lost_motion(rng, joint=None, magnitude=None):
    """0.4-1.2 mrad (1.4-4 arcmin: a reducer's specification to a worn one) on joints
    1-3."""
    j = int(joint) if joint is not None else int(rng.choice([1, 2, 3]))
    m = float(magnitude) if magnitude is not None else float(rng.uniform(4e-4, 1.2e-3))
    return HiddenEffect("lost_motion", j, m)


def _hide_lost_motion(robot, hidden, axis_config):
    _apply_lost_motion(hidden.joint)(robot, [hidden.magnitude])


def _separating_lost_motion(j):
    return (f"reverse joint {j}'s motion with its gear torque kept one way (against "
            "gravity): lost motion follows the motion, a dead zone the torque")


LOST_MOTION = Entry(name="lost_motion", channels=("camera",), shows_in="camera",
                    params=(Param("lost_motion", "rad", 0.0,
                                  note="total play; the link trails by half"),),
                    draw=_draw_lost_motion, apply_hidden=_hide_lost_motion,
                    signatures={"camera": _lost_motion_signatures}, prior=1.0,
                    separated_by=_separating_lost_motion,
                    text="lost motion in the joint's gear: the link trails its motor by half "
                         "the play")
register(LOST_MOTION)
