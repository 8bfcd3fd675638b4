"""The diagnosis catalog's `inertial` entry: a link's (or the payload's) ten lumped
inertial parameters differ from the belief's.

One signature per link j (`joint` = j, the joint that moves link j) and one for the tool
body (the payload, joint None), each the ten columns of the plant's regressor
(identification/inertial/regressor.py) for that body on the measured motion: around the
belief the torque residual is exactly W_b delta_alpha_b (inverse dynamics is linear in
alpha). The selection fits delta_alpha by bounded least squares like every entry (mass
>= 0); the extended model then takes the physically consistent body nearest to the fit
(`consistent_body`: the pseudo-inertia SDP of consistent_fit, weighted by the prior's
scales), so every model file the diagnosis writes has real masses, centres of mass and
inertias. Registered through diagnosis/catalog.py's EXTENSION_MODULES.
"""

import numpy as np

from cornerlab.diagnosis.catalog import (
    INF,
    Entry,
    HiddenEffect,
    Param,
    Signature,
    register,
)
from cornerlab.identification.inertial.regressor import (
    PARAM_NAMES,
    lumped_from_spatial,
    pseudo_inertia,
    spatial_from_lumped,
)

DELTA_NAMES = [f"{p}_delta" for p in PARAM_NAMES]


def consistent_body(alpha, alpha0, min_mass=1e-3, margin=1e-6, information=None):
    """The lumped parameters nearest to alpha (in the belief's scales: 25 % of the mass,
    5 cm x mass for first moments, half the trace for inertias) whose pseudo-inertia is
    positive definite with a margin (margin x the belief's largest pseudo-inertia
    eigenvalue: a body Drake's SpatialInertia accepts, not one on the boundary) and mass
    >= min_mass; alpha itself when it already is.

    information: W^T W of the fit's regressor columns (10 x 10). "Nearest" is then in the
    torque the fit explained (what the motion saw), with the scales only as a small
    ridge: a motion that does not excite a direction leaves it free to become
    consistent, and the projected body predicts the fitted torques."""
    from pydrake.solvers import ClarabelSolver, MathematicalProgram

    alpha = np.asarray(alpha, float)
    eps = margin * max(np.linalg.eigvalsh(pseudo_inertia(np.asarray(alpha0, float))).max(),
                       1e-9)
    if alpha[0] >= min_mass and np.linalg.eigvalsh(pseudo_inertia(alpha)).min() >= eps:
        return alpha
    m0 = max(alpha0[0], min_mass)
    trace = max(0.5 * (alpha0[4] + alpha0[5] + alpha0[6]), 1e-6)
    scale = np.array([0.25 * m0] + [0.05 * m0] * 3 + [trace] * 6)
    prog = MathematicalProgram()
    z = prog.NewContinuousVariables(10, "z")  # alpha = alpha_fit + scale z
    cost = np.eye(10)
    if information is not None:
        H = scale[:, None] * np.asarray(information, float) * scale[None, :]
        cost = H * (10.0 / max(np.trace(H), 1e-300)) + INFORMATION_RIDGE * np.eye(10)
    prog.AddQuadraticCost(2 * cost, np.zeros(10), z, is_convex=True)
    # J(alpha + scale z) - 2 eps I >= 0: the solver's tolerance stays inside eps.
    prog.AddLinearMatrixInequalityConstraint(
        [pseudo_inertia(alpha) - 2 * eps * np.eye(4)]
        + [pseudo_inertia(np.eye(10)[i] * scale[i]) for i in range(10)], z)
    prog.AddBoundingBoxConstraint((min_mass - alpha[0]) / scale[0], INF, z[0])
    result = ClarabelSolver().Solve(prog)
    if not result.is_success():
        raise RuntimeError(f"inertial: no consistent body near {alpha} "
                           f"({result.get_solution_result()})")
    return alpha + scale * result.GetSolution(z)


def _body_target(model, joint):
    return model.tool if joint is None else model.links[joint - 1]


# Weight of the belief's scales beside the motion's information in consistent_body
# (relative to the information's mean eigenvalue).
INFORMATION_RIDGE = 1e-6


def _apply(joint, information=None):
    def apply(model, p):
        target = _body_target(model, joint)
        alpha0 = lumped_from_spatial(target.mass, target.com, target.inertia)
        alpha = consistent_body(alpha0 + np.asarray(p, float), alpha0,
                                information=information)
        mass, com, inertia = spatial_from_lumped(alpha)
        target.mass, target.com = float(mass), [float(c) for c in com]
        target.inertia = [float(v) for v in inertia]

    return apply


def _describe(alpha0):
    def describe(p):
        out = {name: float(v) for name, v in zip(DELTA_NAMES, p, strict=True)}
        alpha = np.asarray(alpha0) + np.asarray(p, float)
        out["mass"] = float(alpha[0])
        if alpha[0] > 0:
            out.update({f"com_{a}": float(v) for a, v in zip("xyz", alpha[1:4] / alpha[0],
                                                             strict=True)})
        return out

    return describe


# Admissible change of a link's mass, as fractions of the belief's (down, up).
LINK_MASS_RANGE = (0.5, 1.0)
# The smallest size a link's centre of mass may move within (m).
MIN_LINK_SIZE = 0.1


def _signatures(ctx):
    """Ten regressor columns per body, interval-meaned like the residual."""
    belief = ctx.belief
    reg, W = ctx.inertial_regressor()
    W = 0.5 * (W + np.concatenate([W[1:], W[-1:]], axis=0))
    out = []
    for k, body in enumerate(reg.bodies):
        is_tool = k >= belief.num_joints
        joint = None if is_tool else body.joint
        alpha0 = reg.alpha0[10 * k:10 * k + 10]
        X = W[:, :, 10 * k:10 * k + 10]
        if not np.any(X):
            continue
        lower, upper = np.full(10, -INF), np.full(10, INF)
        if is_tool:
            lower[0] = -alpha0[0]  # a payload may be anything, but the mass stays >= 0
            words = ("mass < 0",)
        else:
            # A link's mass in a robot file (data sheet, CAD) is wrong by tens of percent,
            # never by its whole self: beyond -50 % / +100 % the fit is absorbing another
            # effect (on the KR300, the axis-2 counterbalance took 339 kg off link 2).
            lower[0], upper[0] = -LINK_MASS_RANGE[0] * alpha0[0], LINK_MASS_RANGE[1] * alpha0[0]
            # Its centre of mass stays on the link: the first moments move by at most its
            # mass times the link's size (the DH a + d of its joint or the next, the
            # longer: the forearm reaches to the wrist; >= 0.1 m).
            size = max([abs(belief.joints[i].a) + abs(belief.joints[i].d)
                        for i in (joint - 1, joint) if i < belief.num_joints]
                       + [MIN_LINK_SIZE])
            reach = alpha0[0] * size
            lower[1:4], upper[1:4] = -reach, reach
            moved = f"a centre of mass moved more than the link's {size:.2f} m"
            words = (f"a link mass change beyond -{LINK_MASS_RANGE[0]:.0%} / "
                     f"+{LINK_MASS_RANGE[1]:.0%} of the belief's", moved, moved, moved)
        flat = X.reshape(-1, 10)
        out.append(Signature(joint, list(DELTA_NAMES), X, _apply(joint, flat.T @ flat),
                             _describe(alpha0),
                             lower=lower, upper=upper, bound_words=words))
    return out


def _draw(rng, joint=None, magnitude=None):
    """The lab twin's draw: link 2 or 3 heavier by 6-12 % (its centre of mass kept; a
    moved centre of mass is the hidden robot file of identification/inertial/hidden.py)."""
    j = int(joint) if joint is not None else int(rng.choice([2, 3]))
    m = float(magnitude) if magnitude is not None else float(rng.uniform(0.06, 0.12))
    return HiddenEffect("inertial", j, m)


def _hide(robot, hidden, axis_config):
    robot.links[hidden.joint - 1].mass *= 1.0 + hidden.magnitude


ENTRY = register(Entry(
    name="inertial", channels=("dynamics",), shows_in="torque",
    params=tuple(Param(name, unit) for name, unit in zip(
        PARAM_NAMES, ("kg", "kg m", "kg m", "kg m", *["kg m^2"] * 6), strict=True)),
    draw=_draw, apply_hidden=_hide, signatures={"dynamics": _signatures}, prior=0.5,
    separated_by=lambda j: ("run the designed excitation (`cornerlab excite`, "
                            "`lab-data --experiment excitation`): every joint at varied "
                            "speeds and accelerations"),
    text="a link's (or the payload's) mass, centre of mass or inertia differs from the "
         "belief's (ten lumped parameters, physically consistent)"))
