"""The effect catalog: everything the diagnosis may name, one entry per effect.

An entry says, in one place:

  name            the effect's name in reports, model notes and `lab-data --effect`;
  channels        the residual channels its signature is built in (controller, dynamics,
                  camera, link: diagnosis/channels/) and `shows_in`, the replay channel
                  (encoder, torque, camera, link) where the extended model must gain;
  params          the model parameters it changes, with units and admissible bounds on the
                  RESULTING model (a dead zone >= 0, a stiffness > 0, friction levels and
                  viscous coefficients >= 0, masses >= 0, delays >= 0);
  draw            the lab twin's realistic draw (joint and magnitude) -> HiddenEffect;
  apply_hidden    how a HiddenEffect is written into a robot parameter file (the lab
                  twin's hidden robot);
  signatures      {channel: builder(ctx) -> [Signature]}: around the belief every effect
                  is linear in its parameters (to first order), so a signature is a
                  regressor X (rows, channel columns, k) with residual ~ X p, with the
                  apply / describe functions of its fitted p and the bounds of p;
  prior           how strongly the diagnosis prefers it within an alias group (higher:
                  more common on real arms, fewer parameters);
  separated_by    the experiment that tells it apart from effects with the same footprint;
  text            one line for reports.

Adding an entry: write its signature builder(s) against the channel contexts
(`CameraContext`, `ControllerContext`, `DynamicsContext`, `LinkContext` below: their
fields are what the channel knows), its `draw` and `apply_hidden`, then
`register(Entry(...))` at the bottom of this module, or from your own module imported by
`load_extensions()` (list it in EXTENSION_MODULES). Bounds are given in the fitted
parameter's units (usually a change of the belief's value), computed from the belief
so that the resulting model is admissible. The catalog never imports the lab twin's
independent truths (truths/).
"""

import dataclasses as dc
import importlib

import numpy as np

from cornerlab.models.effects import StaticTorqueParams, TransmissionParams

INF = np.inf


# ---------------------------------------------------------------------------------------
# the pieces of an entry
# ---------------------------------------------------------------------------------------
@dc.dataclass
class Param:
    name: str
    unit: str
    lower: float = -INF  # admissible range of the resulting model's value
    upper: float = INF
    note: str = ""


@dc.dataclass
class HiddenEffect:
    """What the lab twin hides: an entry's name, its joint and magnitude."""

    effect: str
    joint: int | None
    magnitude: object  # float, or a list for camera_registration (tx, ty, tz, r, p, y)
    field: str = ""  # which length for link_length ("d" or "a")

    def to_json(self):
        return {"effect": self.effect, "joint": self.joint,
                "magnitude": self.magnitude if np.isscalar(self.magnitude)
                else [float(x) for x in self.magnitude], "field": self.field}


@dc.dataclass
class Signature:
    """One fittable hypothesis of an entry in one channel (not yet whitened)."""

    joint: int | None
    param_names: list[str]
    X: np.ndarray  # (rows, channel columns, k), physical units of the channel
    apply: object  # callable(model: RobotParams, p) -> None
    describe: object  # callable(p) -> {name: value}
    lower: np.ndarray | None = None  # bounds of p (admissible resulting model)
    upper: np.ndarray | None = None
    extra_delay: int = 0  # controller channel: the hypothesis' dead time (scanned)
    # Human words for a bound, by parameter index: "backlash < 0".
    bound_words: tuple = ()


@dc.dataclass
class Entry:
    name: str
    channels: tuple
    shows_in: str  # replay channel: encoder, torque, camera or link
    params: tuple
    draw: object  # callable(rng, joint=None, magnitude=None) -> HiddenEffect
    apply_hidden: object  # callable(robot, hidden, axis_config) -> None
    signatures: dict  # {channel: callable(ctx) -> [Signature]}
    prior: float = 1.0
    separated_by: object = None  # callable(joint) -> str
    text: str = ""

    def separating_experiment(self, joint):
        return self.separated_by(joint) if self.separated_by else ""


CATALOG: dict[str, Entry] = {}
# Modules that add entries of their own when imported (e.g. diagnosis/refinement.py's
# forms). Missing modules are skipped so the catalog works while they are written.
EXTENSION_MODULES: list[str] = ["cornerlab.identification.inertial.catalog_entry",
                                 "cornerlab.diagnosis.forms"]


def register(entry: Entry) -> Entry:
    if entry.name in CATALOG:
        raise ValueError(f"catalog entry {entry.name!r} registered twice")
    CATALOG[entry.name] = entry
    return entry


def load_extensions():
    for name in EXTENSION_MODULES:
        try:
            importlib.import_module(name)
        except ModuleNotFoundError as err:
            if err.name != name:
                raise


def entry(name) -> Entry:
    load_extensions()
    if name not in CATALOG:
        raise ValueError(f"unknown effect {name!r}; known: {', '.join(CATALOG)}")
    return CATALOG[name]


def entries_for(channel):
    load_extensions()
    return [e for e in CATALOG.values() if channel in e.channels]


def effect_names():
    load_extensions()
    return tuple(CATALOG)


def verified_in(effect, channel=None) -> tuple:
    """The replay channels where a fitted candidate must gain: its shows_in; for a gear
    effect found by link encoders also the motor encoders (a drive that closes its
    position loop on the link encoder holds the link reading, and the offset or the
    deflection moves the motor instead); for one found in the replayed encoders, those."""
    if channel == "link":
        return ("link", "encoder")
    if channel == "encoder":
        return ("encoder",)
    return (entry(effect).shows_in,)


def shows_in(effect, channel=None) -> str:
    """The replay channel a fitted candidate shows in: a gear effect found by link
    encoders shows in the link channel, one found in the replayed encoders in those,
    otherwise the entry's."""
    if channel in ("link", "encoder"):
        return channel
    return entry(effect).shows_in


# ---------------------------------------------------------------------------------------
# the lab twin's side: draws and hidden robots
# ---------------------------------------------------------------------------------------
def draw_effect(effect, rng, joint=None, magnitude=None) -> HiddenEffect:
    """A hidden effect with joint and magnitude drawn from its entry's range (or given)."""
    return entry(effect).draw(rng, joint, magnitude)


def apply_hidden_effect(robot, hidden: HiddenEffect, axis_config):
    """Write the hidden effect into the robot's parameters (the copy is modified in place)."""
    entry(hidden.effect).apply_hidden(robot, hidden, axis_config)


def _drawer(joints, lo, hi, signed=True, make=None):
    """A draw: joint from `joints` (None: robot-wide), magnitude uniform in [lo, hi]
    (with a random sign when signed)."""

    def draw(rng, joint=None, magnitude=None, *, _name=None):
        sign = rng.choice([-1.0, 1.0])
        j = None if joints is None else (int(joint) if joint is not None
                                         else int(rng.choice(joints)))
        if magnitude is None:
            value = float(rng.uniform(lo, hi))
            magnitude = sign * value if signed else value
        return make(j, magnitude)

    return draw


# ---------------------------------------------------------------------------------------
# channel contexts: what each channel's builder hands the signatures
# ---------------------------------------------------------------------------------------
@dc.dataclass
class ControllerContext:
    belief: object
    r0: np.ndarray  # (N, n) residual of the believed drive law
    by_delay: dict  # {extra samples: (residual, integral, ki_now)}
    hidden: list  # the believed hidden Ki per joint
    gear: list


@dc.dataclass
class DynamicsContext:
    belief: object  # the (link-side) rigid belief the residual is computed with
    friction_belief: object  # whose friction map the residual subtracts
    q: np.ndarray
    v: np.ndarray
    signals: list
    nominal_torques: list  # per signal: belief M qdd + C qd + G
    _regressor: tuple | None = dc.field(default=None, repr=False)

    def inertial_regressor(self):
        """(InertialRegressor of the belief, its stack over the signals' samples
        (N, n, 10 bodies)); identification/inertial/regressor.py. Computed once: the
        payload and the inertial forms both read it (one autodiff inverse dynamics per
        sample)."""
        if self._regressor is None:
            from cornerlab.diagnosis.channels.dynamics import inertia_qdd
            from cornerlab.identification.inertial.regressor import InertialRegressor

            reg = InertialRegressor(self.belief)
            self._regressor = (reg, np.concatenate([reg.stack(s.q, s.qd, inertia_qdd(s))
                                                    for s in self.signals], axis=0))
        return self._regressor


@dc.dataclass
class CameraContext:
    belief: object
    q: np.ndarray  # (M, n) encoders at the camera's times
    p: np.ndarray  # (M, 3) the belief's tool point
    J: np.ndarray  # (M, 3, n) d p / d q
    gear_torque: np.ndarray  # (M, n) torque the gears carry
    # (M, 3) the tool's velocity by the encoders, on rows whose camera shares the axis
    # clock (0 on own-clock rows, where a time shift is the clock's nuisance offset).
    tool_velocity_shared_clock: np.ndarray | None = None


@dc.dataclass
class EncoderContext:
    """The replayed encoders (diagnosis/channels/encoder.py): a signature is the replay's
    sensitivity to a parameter, by one replay of the model with the parameter stepped."""

    belief: object  # the model the residual is of (the belief with the causes so far)
    joints: list  # 1-based joints whose encoder residual stands above its noise
    replayed: np.ndarray  # (N, n) the model's replayed encoders, stacked over the runs
    replay: object  # callable(model) -> (N, n) replayed encoders of `model`, stacked
    # The hidden integral gains the replay uses (the model's own, else the drive's), and
    # the 1-based joints where they act (Ki below them on enough samples).
    hidden_ki: list = dc.field(default_factory=list)
    hidden_active: tuple = ()
    # The torque log's estimate of the hidden gains and its 1-sigma (drive_estimation.py;
    # NaN where not identified): a gain is tried only where the estimate stands 2 sigma
    # off the replay's (beyond the drive's band, which the drive itself takes), and the
    # sensitivity is the secant to it, where the gain most likely is.
    hidden_ki_estimate: list = dc.field(default_factory=list)
    hidden_ki_sigma: list = dc.field(default_factory=list)
    # Joints (1-based, not in `joints`) whose hidden gain the torque log's channel named:
    # only that gain is fitted again here, either way from the named value.
    hidden_refit: tuple = ()
    # {joint: (level change, pre-sliding displacement)}: where the friction entry's
    # two-parameter form takes its secants (a pass after one fitted it elsewhere).
    friction_secants: dict = dc.field(default_factory=dict)

    def own_joint_sensitivities(self, changes, step):
        """{joint: (N, n)} d replayed encoders / d p at p = 0 for each joint's
        changes[joint](model, p), from ONE replay with every change stepped at once: a
        joint's signature keeps its own encoder's column (what another joint's change
        does to it through the arm's coupling is left to the verification's replays)."""
        model = self.belief.copy()
        for change in changes.values():
            change(model, step)
        delta = (self.replay(model) - self.replayed) / step
        out = {}
        for j in changes:
            X = np.zeros_like(delta)
            X[:, j - 1] = delta[:, j - 1]
            out[j] = X
        return out


@dc.dataclass
class LinkContext:
    belief: object
    joints: list  # 0-based joints with link encoders
    gear_torque: np.ndarray  # (N, n)


def _column(rows, width, column, values):
    X = np.zeros((rows, width, 1))
    X[:, column, 0] = values
    return X


def _named(names):
    return lambda p: {name: float(v) for name, v in zip(names, p, strict=True)}


# Reversal of a gear's torque: a dead zone shows only where the sign changes.
MIN_REVERSAL_SHARE = 0.1


def smooth_sign(tau_t):
    scale_t = max(np.percentile(np.abs(tau_t), 90), 1e-6)
    return np.tanh(tau_t / (0.02 * scale_t))


def reverses(sign, share=MIN_REVERSAL_SHARE) -> bool:
    return min(np.mean(sign > 0.5), np.mean(sign < -0.5)) >= share


# ---------------------------------------------------------------------------------------
# friction
# ---------------------------------------------------------------------------------------
FRICTION_FIELDS = ("coulomb_pos", "coulomb_neg", "static_pos", "static_neg", "viscous_pos",
                   "viscous_neg")


def friction_regressors(belief, v, joint):
    """d tau_f / d [dC_pos, dC_neg, db_pos, db_neg] for one joint (levels shift with the
    Stribeck bump's ratio kept)."""
    j = joint - 1
    vj = v[:, j]
    if belief.friction:
        f = belief.friction[j]
        eps, vs_p, vs_n = f.smoothing_velocity, f.stribeck_velocity_pos, f.stribeck_velocity_neg
        ratio_p = f.static_pos / f.coulomb_pos if f.coulomb_pos > 0 else 1.0
        ratio_n = f.static_neg / f.coulomb_neg if f.coulomb_neg > 0 else 1.0
    else:
        eps, vs_p, vs_n, ratio_p, ratio_n = 0.005, 0.1, 0.1, 1.0, 1.0
    s = np.tanh(vj / eps)
    w = 0.5 * (1.0 + s)
    shape_p = s * (1.0 + (ratio_p - 1.0) * np.exp(-(vj / vs_p) ** 2))
    shape_n = s * (1.0 + (ratio_n - 1.0) * np.exp(-(vj / vs_n) ** 2))
    return np.column_stack([w * shape_p, (1 - w) * shape_n, w * vj, (1 - w) * vj])


def _interval_mean(x):
    """Mean over [t_k, t_k+1) of a sampled signal (trapezoid), along the first axis."""
    return 0.5 * (x + np.concatenate([x[1:], x[-1:]], axis=0))


def _friction_levels(belief, joint):
    if not belief.friction:
        return {name: 0.0 for name in FRICTION_FIELDS}
    f = belief.friction[joint - 1]
    return {name: getattr(f, name) for name in FRICTION_FIELDS}


def _friction_signatures(ctx: DynamicsContext):
    out = []
    n = ctx.belief.num_joints
    names = ["coulomb_pos_delta", "coulomb_neg_delta", "viscous_pos_delta", "viscous_neg_delta"]
    for j in range(1, n + 1):
        X = np.zeros((len(ctx.v), n, 4))
        X[:, j - 1, :] = _interval_mean(friction_regressors(ctx.friction_belief, ctx.v, j))
        lv = _friction_levels(ctx.friction_belief, j)
        # Every level of the resulting map >= 0: delta >= -current level.
        lower = -np.array([lv["coulomb_pos"], lv["coulomb_neg"], lv["viscous_pos"],
                           lv["viscous_neg"]])
        out.append(Signature(j, names, X, _apply_friction(j), _describe_friction(lv),
                             lower=lower, upper=np.full(4, INF),
                             bound_words=("Coulomb friction (v > 0) < 0",
                                          "Coulomb friction (v < 0) < 0",
                                          "viscous friction (v > 0) < 0",
                                          "viscous friction (v < 0) < 0")))
    return out


def _friction_scale_signatures(ctx: DynamicsContext):
    """The whole map of a joint scaled, tau_f -> (1 + s) tau_f (grease temperature, wear:
    every level moves together): one parameter where the four-level form has four, so a
    change of a few per cent is not lost to the four-parameter penalty. Same entry, same
    key: the selection keeps whichever of the two fits a joint better."""
    from cornerlab.diagnosis.channels.dynamics import belief_friction

    if not ctx.friction_belief.friction:
        return []
    n = ctx.belief.num_joints
    tau_f = _interval_mean(belief_friction(ctx.friction_belief, ctx.v))
    out = []
    for j in range(1, n + 1):
        if not np.any(tau_f[:, j - 1]):
            continue
        X = np.zeros((len(ctx.v), n, 1))
        X[:, j - 1, 0] = tau_f[:, j - 1]
        out.append(_friction_scale_signature(j, X))
    return out


def _friction_scale_signature(joint, X):
    return Signature(joint, ["relative_level_change"], X, _apply_friction_scale(joint),
                     _named(["relative_level_change"]), lower=np.array([-1.0]),
                     upper=np.array([INF]), bound_words=("friction levels < 0",))


def _apply_friction_scale(joint):
    def apply(model, p):
        f = model.friction[joint - 1]
        for name in FRICTION_FIELDS:
            setattr(f, name, max(0.0, getattr(f, name) * (1.0 + float(p[0]))))

    return apply


# The steps the encoder channel's friction sensitivities are replayed with: the scale,
# and the pre-sliding displacement (rad; the geometric middle of the 0.05-0.2 mrad that
# gear micro-displacements span, systems/robot_friction.py).
FRICTION_SCALE_STEP = 0.1
PRESLIDING_STEP = 1e-4
# Largest pre-sliding displacement a fit may give (rad): 3 arcmin, the top of the
# micro-displacements reported for robot gears.
PRESLIDING_MAX = 8.7e-4


def _friction_scale_encoder(ctx: EncoderContext):
    """The friction scale seen through the closed loop: a torque the model lacks moves the
    encoders by what the position loop lets through (1e-5 rad for 0.1 N m), far above
    their quantization, where the torque log's noise hides it. One replay for all joints.

    With it, the level together with a change of the pre-sliding displacement: at a
    reversal a gear with pre-sliding is a spring, not the map's jump, and the loop's
    error there is what the encoders see most. Same entry and key: the selection keeps
    the one-parameter scale unless the second parameter pays its way."""
    changes = {}
    for j in ctx.joints:
        f = ctx.belief.friction[j - 1] if ctx.belief.friction else None
        if f is not None and any(getattr(f, name) for name in FRICTION_FIELDS):
            apply = _apply_friction_scale(j)
            changes[j] = lambda model, p, a=apply: a(model, [p])
    if not changes:
        return []
    X = ctx.own_joint_sensitivities(changes, FRICTION_SCALE_STEP)
    return ([_friction_scale_signature(j, X[j][:, :, None]) for j in changes]
            + _presliding_signatures(ctx, list(changes)))


def _presliding_signatures(ctx: EncoderContext, joints):
    """The level s and pre-sliding displacement x_p of each joint's friction, by secants
    to a point (s1, x1): X_x = [enc(0, x1) - enc(0, 0)] / x1, X_s = [enc(s1, x1) -
    enc(0, x1)] / s1, so X [s1, x1] is the replay's change at that point exactly. The
    encoders answer x_p far from linearly (a +81 % LuGre truth fitted at +70 % on
    tangents at the belief); the point is (FRICTION_SCALE_STEP, PRESLIDING_STEP) at
    first, then where a pass fitted it (ctx.friction_secants). Two replays, every joint
    stepped at once (own columns, as own_joint_sensitivities)."""
    points = {j: ctx.friction_secants.get(j, (FRICTION_SCALE_STEP, PRESLIDING_STEP))
              for j in joints}
    sliding = ctx.belief.copy()
    for j, (_, x1) in points.items():
        _apply_presliding(j)(sliding, [x1])
    sliding_enc = ctx.replay(sliding)
    both = sliding.copy()
    for j, (s1, _) in points.items():
        _apply_friction_scale(j)(both, [s1])
    both_enc = ctx.replay(both)
    out = []
    for j, (s1, x1) in points.items():
        X = np.zeros(ctx.replayed.shape + (2,))
        X[:, j - 1, 0] = (both_enc[:, j - 1] - sliding_enc[:, j - 1]) / s1
        X[:, j - 1, 1] = (sliding_enc[:, j - 1] - ctx.replayed[:, j - 1]) / x1
        x_p = ctx.belief.friction[j - 1].presliding_displacement
        apply_level, apply_presliding = _apply_friction_scale(j), _apply_presliding(j)

        def apply(model, p, a=apply_level, b=apply_presliding):
            a(model, p[:1])
            b(model, p[1:])

        out.append(Signature(j, list(PRESLIDING_NAMES), X, apply, _named(PRESLIDING_NAMES),
                             lower=np.array([-1.0, -x_p]),
                             upper=np.array([INF, PRESLIDING_MAX - x_p]),
                             bound_words=("friction levels < 0",
                                          "pre-sliding displacement < 0")))
    return out


PRESLIDING_NAMES = ("relative_level_change", "presliding_displacement_delta")


def _apply_presliding(joint):
    def apply(model, p):
        f = model.friction[joint - 1]
        f.presliding_displacement = min(PRESLIDING_MAX, max(
            0.0, f.presliding_displacement + float(p[0])))

    return apply


def _describe_friction(levels):
    fc = levels["coulomb_pos"] + levels["coulomb_neg"]

    def describe(p):
        out = _named(["coulomb_pos_delta", "coulomb_neg_delta", "viscous_pos_delta",
                      "viscous_neg_delta"])(p)
        # One number for "how wrong the map is": the change of the Coulomb levels
        # relative to the belief's.
        out["relative_level_change"] = float((p[0] + p[1]) / fc) if fc > 0 else None
        return out

    return describe


def _apply_friction(joint):
    def apply(model, p):
        from cornerlab.models.robot_params import JointFriction

        if not model.friction:
            model.friction = [JointFriction() for _ in model.joints]
        f = model.friction[joint - 1]
        for side, dc_level, db in (("pos", p[0], p[2]), ("neg", p[1], p[3])):
            fc = getattr(f, f"coulomb_{side}")
            ratio = getattr(f, f"static_{side}") / fc if fc > 0 else 1.0
            new_fc = max(0.0, fc + float(dc_level))
            setattr(f, f"coulomb_{side}", new_fc)
            setattr(f, f"static_{side}", max(0.0, new_fc * ratio))
            setattr(f, f"viscous_{side}", max(0.0, getattr(f, f"viscous_{side}") + float(db)))

    return apply


def _hide_friction(robot, hidden, axis_config):
    _apply_friction_scale(hidden.joint)(robot, [hidden.magnitude])


register(Entry(
    name="friction", channels=("dynamics", "encoder"), shows_in="torque",
    params=(Param("coulomb_pos", "N m", 0.0), Param("coulomb_neg", "N m", 0.0),
            Param("viscous_pos", "N m s/rad", 0.0), Param("viscous_neg", "N m s/rad", 0.0),
            Param("presliding_displacement", "rad", 0.0, PRESLIDING_MAX,
                  "fitted with the level, through the closed loop")),
    draw=_drawer([1, 2, 3], 0.4, 1.0, make=lambda j, m: HiddenEffect("friction", j, m)),
    apply_hidden=_hide_friction, signatures={"dynamics": lambda ctx: (
        _friction_signatures(ctx) + _friction_scale_signatures(ctx)),
        "encoder": _friction_scale_encoder}, prior=3.0,
    separated_by=lambda j: f"run joint {j} at several constant speeds in both directions",
    text="the joint's friction levels differ from the belief's map"))


# ---------------------------------------------------------------------------------------
# static torque (a balancer-like A sin q + B cos q)
# ---------------------------------------------------------------------------------------
def _static_signatures(ctx: DynamicsContext):
    out = []
    n = ctx.belief.num_joints
    for j in range(1, n + 1):
        # No constant term: a constant looks like a friction bias over one direction of
        # motion and extrapolates badly to other configurations.
        X = np.zeros((len(ctx.v), n, 2))
        X[:, j - 1, :] = -np.column_stack([np.sin(ctx.q[:, j - 1]), np.cos(ctx.q[:, j - 1])])
        out.append(Signature(j, ["sin_amplitude", "cos_amplitude"], _interval_mean(X),
                             _apply_static(j), _describe_static))
    return out


def _describe_static(p):
    return {"sin_amplitude": float(p[0]), "cos_amplitude": float(p[1]),
            "amplitude": float(np.hypot(p[0], p[1]))}


def _apply_static(joint):
    def apply(model, p):
        model.effects.static_torques.append(StaticTorqueParams(
            joint=joint, sin_amplitude=float(p[0]), cos_amplitude=float(p[1])))

    return apply


register(Entry(
    name="static_torque", channels=("dynamics",), shows_in="torque",
    params=(Param("sin_amplitude", "N m"), Param("cos_amplitude", "N m")),
    draw=_drawer([2], 8.0, 25.0, make=lambda j, m: HiddenEffect("static_torque", j, m)),
    apply_hidden=lambda robot, h, axis: robot.effects.static_torques.append(
        StaticTorqueParams(joint=h.joint, sin_amplitude=h.magnitude)),
    signatures={"dynamics": _static_signatures}, prior=1.0,
    separated_by=lambda j: f"hold joint {j} at rest at several angles (no friction)",
    text="a configuration-dependent torque (spring balancer) the belief lacks"))


# ---------------------------------------------------------------------------------------
# payload (a mass on the flange with its centre of mass)
# ---------------------------------------------------------------------------------------
def _payload_signatures(ctx: DynamicsContext):
    """Mass and first moments of a payload on the flange: the tool body's four regressor
    columns (m, hx, hy, hz; identification/inertial/regressor.py). Inverse dynamics is
    linear in them; the payload's own inertia about the flange, m |c|^2, is second order
    (refined by the replay, diagnosis/refinement.py)."""
    reg, W = ctx.inertial_regressor()
    k = len(reg.bodies) - 1  # the tool body, or the last link (both in the flange frame)
    W = W[:, :, 10 * k:10 * k + 4]
    tool = ctx.belief.tool
    names = ["mass_delta", "hx_delta", "hy_delta", "hz_delta"]
    return [Signature(None, names, _interval_mean(W), _apply_payload, _describe_payload,
                      lower=np.array([-tool.mass, -INF, -INF, -INF]),
                      upper=np.full(4, INF), bound_words=("tool mass < 0",))]


def _describe_payload(p):
    out = {"mass_delta": float(p[0]), "hx_delta": float(p[1]), "hy_delta": float(p[2]),
           "hz_delta": float(p[3])}
    # The payload's centre of mass (flange frame), when it adds mass.
    if p[0] > 0:
        out.update({f"com_{a}": float(h / p[0]) for a, h in zip("xyz", p[1:4], strict=True)})
    return out


def add_point_mass(tool, mass, com):
    """The tool with a point mass `mass` at `com` (flange frame) added (or, for a negative
    mass, taken away with no inertia change): mass, centre of mass and the central
    inertia by the parallel-axis theorem."""
    m0, c0 = tool.mass, np.asarray(tool.com, float)
    c = np.asarray(com, float)
    total = m0 + mass
    if total <= 0:
        tool.mass = 0.0
        return
    c_new = (m0 * c0 + mass * c) / total
    I = np.array(tool.inertia, float)
    Ic = np.array([[I[0], I[3], I[4]], [I[3], I[1], I[5]], [I[4], I[5], I[2]]])

    def shift(m, r):  # inertia of a point mass m at r about the origin (outer form)
        return m * (r @ r * np.eye(3) - np.outer(r, r))

    if mass > 0:
        # About the new centre: the old body's inertia moved, plus the point mass.
        Ic = Ic + shift(m0, c0 - c_new) + shift(mass, c - c_new)
    tool.mass, tool.com = float(total), [float(x) for x in c_new]
    tool.inertia = [float(Ic[0, 0]), float(Ic[1, 1]), float(Ic[2, 2]), float(Ic[0, 1]),
                    float(Ic[0, 2]), float(Ic[1, 2])]


def _apply_payload(model, p):
    p = np.asarray(p, float)
    tool = model.tool
    if p[0] > 0:
        add_point_mass(tool, float(p[0]), p[1:4] / p[0])  # its first moments m c
    else:
        h = tool.mass * np.asarray(tool.com, float) + p[1:4]
        tool.mass = max(0.0, tool.mass + float(p[0]))
        if tool.mass > 0:
            tool.com = [float(x) for x in h / tool.mass]


def _hide_payload(robot, hidden, axis_config):
    """magnitude: kg at the tool's centre of mass, or [kg, cx, cy, cz] (m, flange frame)."""
    m = np.atleast_1d(np.asarray(hidden.magnitude, float))
    com = m[1:4] if m.size == 4 else np.asarray(robot.tool.com, float)
    add_point_mass(robot.tool, float(m[0]), com)


def _draw_payload(rng, joint=None, magnitude=None):
    """1-3 kg whose centre of mass sits 2-5 cm off the flange axis (x and y, signs drawn)
    and 2-6 cm out along it."""
    if magnitude is not None:
        return HiddenEffect("payload", None, magnitude if np.isscalar(magnitude)
                            else [float(x) for x in magnitude])
    off = rng.uniform(0.02, 0.05) * np.array([np.cos(a := rng.uniform(0, 2 * np.pi)),
                                              np.sin(a)])
    return HiddenEffect("payload", None, [float(rng.uniform(1.0, 3.0)), float(off[0]),
                                          float(off[1]), float(rng.uniform(0.02, 0.06))])


register(Entry(
    name="payload", channels=("dynamics",), shows_in="torque",
    params=(Param("mass", "kg", 0.0), Param("hx", "kg m"), Param("hy", "kg m"),
            Param("hz", "kg m")),
    draw=_draw_payload,
    apply_hidden=_hide_payload, signatures={"dynamics": _payload_signatures}, prior=2.0,
    separated_by=lambda j: "move the wrist through large accelerations (inertia, not only "
                           "gravity)",
    text="a mass at the tool the belief lacks, with its centre of mass (first moments)"))


# ---------------------------------------------------------------------------------------
# the drive: extra dead time and a hidden integral gain
# ---------------------------------------------------------------------------------------
def _delay_signatures(ctx: ControllerContext):
    out = []
    for extra, (r_e, _, _) in sorted(ctx.by_delay.items()):
        if extra == 0:
            continue
        # The residual change when the hypothesis is adopted (a discrete scan).
        out.append(Signature(None, ["extra_delay_samples"], (ctx.r0 - r_e)[:, :, None],
                             _apply_delay(extra), lambda p, e=extra: {"extra_delay_samples":
                                                                       int(e)},
                             extra_delay=extra))
    return out


def _apply_delay(extra):
    def apply(model, p):
        model.effects.extra_delay_samples += int(extra)

    return apply


def _hidden_signatures(ctx: ControllerContext):
    out = []
    integral, ki_now = ctx.by_delay[0][1], ctx.by_delay[0][2]
    for j in range(ctx.belief.num_joints):
        # Only where the hidden gain is the effective one (Ki below it): Ki = 0 runs.
        active = ki_now[:, j] <= ctx.hidden[j]
        col = np.where(active, ctx.gear[j] * integral[:, j], 0.0)
        if not np.any(col):
            continue
        out.append(Signature(j + 1, ["hidden_ki_delta"], _column(len(col), len(ctx.gear), j,
                                                                 col),
                             _apply_hidden(j, ctx.hidden),
                             lambda p, j=j, h=ctx.hidden: {"hidden_ki": float(h[j] + p[0])},
                             lower=np.array([-ctx.hidden[j]]), upper=np.array([INF]),
                             bound_words=("hidden integral gain < 0",)))
    return out


def _apply_hidden(j, hidden):
    def apply(model, p):
        if not model.effects.hidden_ki:
            model.effects.hidden_ki = list(hidden)
        model.effects.hidden_ki[j] = max(0.0, float(hidden[j] + p[0]))

    return apply


def _hide_integrator(robot, hidden, axis_config):
    hidden_ki = list(robot.effects.hidden_ki or axis_config.hidden_ki)
    hidden_ki[hidden.joint - 1] = hidden.magnitude
    robot.effects.hidden_ki = hidden_ki


def _draw_delay(rng, joint=None, magnitude=None):
    return HiddenEffect("delay", None, int(magnitude) if magnitude is not None
                        else int(rng.integers(2, 5)))  # beyond the drive's +-1 tolerance


register(Entry(
    name="delay", channels=("controller",), shows_in="encoder",
    params=(Param("extra_delay_samples", "samples", 0.0),),
    draw=_draw_delay,
    apply_hidden=lambda robot, h, axis: setattr(
        robot.effects, "extra_delay_samples", robot.effects.extra_delay_samples + int(h.magnitude)),
    signatures={"controller": _delay_signatures}, prior=2.0,
    separated_by=lambda j: "a fast reference step on one joint (dead time before any response)",
    text="extra dead time in the drive's reference path"))


def _encoder_delay_camera(ctx: CameraContext):
    """The encoders read the motion of d seconds ago: the camera sees the tool where the
    encoders will be, r = p(q(t + d)) - p(q(t)) ~ v_tool d. Only a camera on the axis
    clock tells this from its own clock offset."""
    v = ctx.tool_velocity_shared_clock
    if v is None or not np.any(v):
        return []
    current = ctx.belief.effects.encoder_delay
    return [Signature(None, ["encoder_delay"], v[:, :, None], _apply_encoder_delay,
                      lambda p, c=current: {"encoder_delay": float(c + p[0])},
                      lower=np.array([-current]), upper=np.array([INF]),
                      bound_words=("encoder dead time < 0",))]


def _apply_encoder_delay(model, p):
    model.effects.encoder_delay = max(0.0, float(model.effects.encoder_delay + p[0]))


def _draw_encoder_delay(rng, joint=None, magnitude=None):
    # 1-6 ms: a field bus and a drive's measurement filter (0.25-1.5 axis samples).
    return HiddenEffect("encoder_delay", None, float(magnitude) if magnitude is not None
                        else float(rng.uniform(0.001, 0.006)))


register(Entry(
    name="encoder_delay", channels=("camera",), shows_in="camera",
    params=(Param("encoder_delay", "s", 0.0, note="the motor encoders' dead time"),),
    draw=_draw_encoder_delay,
    apply_hidden=lambda robot, h, axis: setattr(
        robot.effects, "encoder_delay", robot.effects.encoder_delay + float(h.magnitude)),
    signatures={"camera": _encoder_delay_camera}, prior=1.5,
    separated_by=lambda j: "a camera triggered by the axis computer (a shared clock): "
                           "the tool leads the encoders by their dead time",
    text="the motor encoders report the position of a few milliseconds ago"))

# How far (in its sigma) the torque log's estimate must stand from the replay's hidden
# gain for the encoder channel to try that gain.
HIDDEN_KI_SIGMAS = 2.0
# The shortest secant, as a share of the replay's gain: the replay's encoders are
# quantized, so a smaller step's response is mostly their steps. A gain the torque log's
# channel named is tried again from the secant to (1 + this) x its value.
MIN_SECANT_SHARE = 0.05


def _hidden_steps(ctx: EncoderContext):
    """{joint: step} of the hidden gains to try: where the torque log puts the gain
    HIDDEN_KI_SIGMAS off the replay's. Within the drive's band the drive takes the
    estimate (and the replay refines it), so only a gain beyond the band is tried. The
    encoders respond to the gain less than linearly (a larger integral gain leaves less
    error to integrate): a tangent at the band's edge extrapolated to twice it came out
    11 % low (3.13 for 3.52), so the step is the secant to the estimate. A gain the torque
    log's channel named (ctx.hidden_refit) is tried from the secant to the estimate when
    that is far enough, else to (1 + MIN_SECANT_SHARE) x the named gain."""
    n = len(ctx.hidden_ki)
    estimate = list(ctx.hidden_ki_estimate) or [np.nan] * n
    sigma = list(ctx.hidden_ki_sigma) or [np.nan] * n
    steps = {}
    for j in ctx.joints:
        h, est, sd = ctx.hidden_ki[j - 1], estimate[j - 1], sigma[j - 1]
        step = secant_step(h, est)
        if j in ctx.hidden_active and h > 0 and step is not None and np.isfinite(sd) \
                and abs(step) > HIDDEN_KI_SIGMAS * sd:
            steps[j] = step
    for j in ctx.hidden_refit:
        h = ctx.hidden_ki[j - 1]
        if j in ctx.hidden_active and h > 0:
            steps[j] = refit_step(h, estimate[j - 1])
    return steps


def secant_step(h, point):
    """The secant's step from the replay's hidden gain h to `point`, None when `point` is
    unknown or nearer h than MIN_SECANT_SHARE of it."""
    if not np.isfinite(point) or abs(point - h) < MIN_SECANT_SHARE * h:
        return None
    return float(point - h)


def refit_step(h, point):
    """The secant's step for a named gain h fitted again: to `point` when far enough, else
    MIN_SECANT_SHARE h towards it (up while it is unknown). The encoders answer the gain
    less than linearly, so a fit below h taken on the secant up to 1.05 h comes out high:
    seed 20's case 236, 3.873 +- 0.004 for 3.847 hidden, on the secant 3.95-4.15."""
    step = secant_step(h, point)
    if step is not None:
        return step
    down = np.isfinite(point) and point < h
    return -MIN_SECANT_SHARE * h if down else MIN_SECANT_SHARE * h


def _hidden_encoder(ctx: EncoderContext):
    """The hidden integral gain seen through the closed loop: on a run with Ki = 0 its
    integral torque moves the encoders far above their resolution, where the torque log
    shows it only ~10 % above its noise (drive_replay_fit.py). One replay for all joints."""
    hidden = list(ctx.hidden_ki)
    steps = _hidden_steps(ctx)
    if not steps:
        return []
    changes = {j: (lambda model, p, j=j, s=s: _apply_hidden(j - 1, hidden)(model, [p * s]))
               for j, s in steps.items()}
    X = ctx.own_joint_sensitivities(changes, 1.0)
    out = []
    for j, s in steps.items():
        # The replay's gain is the band's edge (the drive takes an estimate beyond it to
        # the edge), so beyond the band is the estimate's side of it; a fit back inside
        # is the drive's own gain, mis-read by the torque log (a ripple on its torque).
        lower, upper = (0.0, INF) if s > 0 else (-hidden[j - 1], 0.0)
        if j in ctx.hidden_refit:  # the named gain is not a band's edge: either way
            lower, upper = -hidden[j - 1], INF
        out.append(Signature(j, ["hidden_ki_delta"], X[j][:, :, None] / s,
                             _apply_hidden(j - 1, hidden),
                             lambda p, j=j: {"hidden_ki": float(hidden[j - 1] + p[0])},
                             lower=np.array([lower]), upper=np.array([upper]),
                             bound_words=("hidden integral gain back inside the drive's band",)))
    return out


register(Entry(
    # It shows in the encoders: on a Ki = 0 run the loop turns the integral torque into
    # motion far above the encoders' resolution, while in the torque log it is ~10 % of
    # the noise (a controller-channel fit the torque replay rejected, gaining -0.5 %).
    name="hidden_integrator", channels=("controller", "encoder"), shows_in="encoder",
    params=(Param("hidden_ki", "Table 2.1 units", 0.0),),
    draw=_drawer([1, 2, 3], 3.0, 6.0, signed=False,
                 make=lambda j, m: HiddenEffect("hidden_integrator", j, m)),
    apply_hidden=_hide_integrator, signatures={"controller": _hidden_signatures,
                                               "encoder": _hidden_encoder}, prior=1.5,
    separated_by=lambda j: f"hold joint {j} against a constant load with Ki = 0",
    text="the drive's integral gain that stays when Ki = 0 differs from the belief's"))


# ---------------------------------------------------------------------------------------
# kinematics: joint offsets, link lengths, the camera's registration
# ---------------------------------------------------------------------------------------
def _offset_camera(ctx: CameraContext):
    n = ctx.belief.num_joints
    return [Signature(j, ["zero_offset"], ctx.J[:, :, j - 1:j], _apply_joint_offset(j),
                      _named(["zero_offset"])) for j in range(1, n + 1)]


def _offset_link(ctx: LinkContext):
    m = len(ctx.joints)
    N = len(ctx.gear_torque)
    return [Signature(j + 1, ["zero_offset"], _column(N, m, c, np.ones(N)),
                      _apply_joint_offset(j + 1), _named(["zero_offset"]))
            for c, j in enumerate(ctx.joints)]


def _apply_joint_offset(joint):
    def apply(model, p):
        model.joints[joint - 1].zero_offset += float(p[0])

    return apply


def _hide_offset(robot, hidden, axis_config):
    robot.joints[hidden.joint - 1].zero_offset += hidden.magnitude


register(Entry(
    name="joint_offset", channels=("camera", "link"), shows_in="camera",
    params=(Param("zero_offset", "rad"),),
    # Joint 1's offset is the camera's yaw (an alias the diagnosis reports).
    draw=_drawer([2, 3], 4e-4, 1.5e-3, make=lambda j, m: HiddenEffect("joint_offset", j, m)),
    apply_hidden=_hide_offset, signatures={"camera": _offset_camera, "link": _offset_link},
    prior=3.0,
    separated_by=lambda j: f"move joint {j} over a wider range (an offset is the same angle "
                           "everywhere)",
    text="the motor encoder's zero differs from the belief's"))


def _length_signatures(ctx: CameraContext, h=1e-6):
    from cornerlab.diagnosis.channels.camera import tool_points

    out = []
    for j in range(1, ctx.belief.num_joints + 1):
        lengths = [f for f in ("d", "a") if getattr(ctx.belief.joints[j - 1], f) != 0.0]
        if not lengths:
            continue
        cols = []
        for field in lengths:
            plus, minus = ctx.belief.copy(), ctx.belief.copy()
            setattr(plus.joints[j - 1], field, getattr(plus.joints[j - 1], field) + h)
            setattr(minus.joints[j - 1], field, getattr(minus.joints[j - 1], field) - h)
            cols.append((tool_points(plus, ctx.q) - tool_points(minus, ctx.q)) / (2 * h))
        names = [f"{f}_delta" for f in lengths]
        out.append(Signature(j, names, np.stack(cols, axis=-1), _apply_length(j, lengths),
                             _named(names)))
    return out


def _apply_length(joint, lengths):
    def apply(model, p):
        for field, value in zip(lengths, p, strict=True):
            setattr(model.joints[joint - 1], field,
                    getattr(model.joints[joint - 1], field) + float(value))

    return apply


def _draw_length(rng, joint=None, magnitude=None):
    sign = rng.choice([-1.0, 1.0])
    j = int(joint) if joint is not None else int(rng.choice([2, 4]))
    m = magnitude if magnitude is not None else sign * float(rng.uniform(5e-4, 2e-3))
    return HiddenEffect("link_length", j, m, field="a" if j == 2 else "d")


def _hide_length(robot, hidden, axis_config):
    joint = robot.joints[hidden.joint - 1]
    setattr(joint, hidden.field, getattr(joint, hidden.field) + hidden.magnitude)


register(Entry(
    name="link_length", channels=("camera",), shows_in="camera",
    params=(Param("d", "m"), Param("a", "m")),
    draw=_draw_length, apply_hidden=_hide_length, signatures={"camera": _length_signatures},
    prior=2.0,
    separated_by=lambda j: f"measure the tool at rest at several angles of joint {j}",
    text="a DH length (d or a) differs from the belief's"))


def skew(p):
    z = np.zeros(len(p))
    return np.stack([np.stack([z, -p[:, 2], p[:, 1]], -1), np.stack([p[:, 2], z, -p[:, 0]], -1),
                     np.stack([-p[:, 1], p[:, 0], z], -1)], axis=1)


def _registration_signatures(ctx: CameraContext):
    reg = np.concatenate([np.broadcast_to(np.eye(3), (len(ctx.p), 3, 3)), -skew(ctx.p)], axis=2)
    names = ["tx", "ty", "tz", "roll", "pitch", "yaw"]
    return [Signature(None, names, reg, _apply_registration, _named(names))]


def _apply_registration(model, p):
    model.effects.camera_translation = list(np.asarray(model.effects.camera_translation)
                                            + p[:3])
    model.effects.camera_rpy = list(np.asarray(model.effects.camera_rpy) + p[3:])


def _draw_registration(rng, joint=None, magnitude=None):
    if magnitude is not None:
        return HiddenEffect("camera_registration", None, list(magnitude))
    t = rng.uniform(3e-4, 1e-3, 3) * rng.choice([-1, 1], 3)
    r = rng.uniform(5e-4, 1.5e-3, 3) * rng.choice([-1, 1], 3)
    return HiddenEffect("camera_registration", None, [*t, *r])


def _hide_registration(robot, hidden, axis_config):
    robot.effects.camera_translation = list(hidden.magnitude[:3])
    robot.effects.camera_rpy = list(hidden.magnitude[3:])


register(Entry(
    name="camera_registration", channels=("camera",), shows_in="camera",
    params=(Param("tx", "m"), Param("ty", "m"), Param("tz", "m"), Param("roll", "rad"),
            Param("pitch", "rad"), Param("yaw", "rad")),
    draw=_draw_registration, apply_hidden=_hide_registration,
    signatures={"camera": _registration_signatures}, prior=2.5,
    separated_by=lambda j: "measure a calibration target fixed in the base frame",
    text="the camera's base frame is registered with a rotation and shift"))


# ---------------------------------------------------------------------------------------
# gears: a dead zone (backlash) and an elastic gear
# ---------------------------------------------------------------------------------------
def _transmission(model, joint):
    for tr in model.effects.transmissions:
        if tr.joint == joint:
            return tr
    tr = TransmissionParams(joint=joint)
    model.effects.transmissions.append(tr)
    return tr


def _current_gear(belief, joint):
    for tr in belief.effects.transmissions:
        if tr.joint == joint:
            return tr
    return None


def _backlash_bounds(belief, joint):
    tr = _current_gear(belief, joint)
    return np.array([-(tr.backlash if tr else 0.0)]), np.array([INF])


def _backlash_camera(ctx: CameraContext):
    out = []
    for j in range(1, min(ctx.belief.num_joints, 3) + 1):
        s = smooth_sign(ctx.gear_torque[:, j - 1])
        lo, hi = _backlash_bounds(ctx.belief, j)
        out.append(Signature(j, ["backlash"], -0.5 * s[:, None, None] * ctx.J[:, :, j - 1:j],
                             _apply_backlash(j), _named(["backlash"]), lower=lo, upper=hi,
                             bound_words=("backlash < 0",)))
    return out


def _backlash_link(ctx: LinkContext):
    out = []
    N, m = len(ctx.gear_torque), len(ctx.joints)
    for c, j in enumerate(ctx.joints):
        s = smooth_sign(ctx.gear_torque[:, j])
        # A dead zone shows only where the gear's torque reverses; on a gear loaded one
        # way all run (the KR300's axis 3 under gravity) it is an offset in disguise.
        if not reverses(s):
            continue
        lo, hi = _backlash_bounds(ctx.belief, j + 1)
        out.append(Signature(j + 1, ["backlash"], _column(N, m, c, -0.5 * s),
                             _apply_backlash(j + 1), _named(["backlash"]), lower=lo, upper=hi,
                             bound_words=("backlash < 0",)))
    return out


def _apply_backlash(joint):
    def apply(model, p):
        tr = _transmission(model, joint)
        # A dead zone on a joint the model holds rigid sits on the stiffest gear the
        # replay takes: the drivetrain's default 1e5 N m/rad would add ~1 mrad of elastic
        # deflection at axis 1's torques that the form does not name (a 3 mrad gap was
        # replayed as 2.8 mrad).
        if tr.stiffness <= 0:
            tr.stiffest = True
        tr.backlash = max(0.0, tr.backlash + float(p[0]))

    return apply


def _hide_backlash(robot, hidden, axis_config):
    # A gap on the stiffest gear the step allows (~4e5 N m/rad on the IRB 1600's axis 1,
    # ~0.05 mrad of elastic deflection at its torques: a tenth of the smallest gap drawn).
    robot.effects.transmissions.append(TransmissionParams(
        joint=hidden.joint, backlash=hidden.magnitude, stiffest=True))


register(Entry(
    name="backlash", channels=("camera", "link"), shows_in="camera",
    params=(Param("backlash", "rad", 0.0, note="total width of the dead zone"),),
    # Axis 1 only: on gravity-loaded axes the gear stays on one flank and the gap never
    # shows; it shows where the torque reverses (thesis 4.1.2: backlash at reversals).
    draw=_drawer([1], 4e-4, 1.2e-3, signed=False,
                 make=lambda j, m: HiddenEffect("backlash", j, m)),
    apply_hidden=_hide_backlash, signatures={"camera": _backlash_camera, "link": _backlash_link},
    prior=1.0,
    separated_by=lambda j: f"reverse joint {j}'s gear torque (move it against and with "
                           "gravity, or load it both ways)",
    text="a dead zone in the joint's gear"))


# Smallest compliance a fit may give (rad/(N m)): a stiffness below 1e9 N m/rad.
MIN_COMPLIANCE = 1e-9


def _compliance_bounds(belief, joint):
    tr = _current_gear(belief, joint)
    current = 1.0 / tr.stiffness if tr and tr.stiffness > 0 else 0.0
    return np.array([MIN_COMPLIANCE - current]), np.array([INF])


def _elasticity_camera(ctx: CameraContext):
    out = []
    for j in range(1, min(ctx.belief.num_joints, 3) + 1):
        lo, hi = _compliance_bounds(ctx.belief, j)
        tau_t = ctx.gear_torque[:, j - 1]
        out.append(Signature(j, ["compliance"], -tau_t[:, None, None] * ctx.J[:, :, j - 1:j],
                             _apply_elasticity(j), _describe_compliance, lower=lo, upper=hi,
                             bound_words=("stiffness <= 0",)))
    return out


def _elasticity_link(ctx: LinkContext):
    N, m = len(ctx.gear_torque), len(ctx.joints)
    out = []
    for c, j in enumerate(ctx.joints):
        lo, hi = _compliance_bounds(ctx.belief, j + 1)
        out.append(Signature(j + 1, ["compliance"], _column(N, m, c, -ctx.gear_torque[:, j]),
                             _apply_elasticity(j + 1), _describe_compliance, lower=lo,
                             upper=hi, bound_words=("stiffness <= 0",)))
    return out


def _describe_compliance(p):
    c = float(p[0])
    return {"compliance": c, "stiffness": float(1.0 / c) if c > 0 else None}


def _apply_elasticity(joint):
    def apply(model, p):
        tr = _transmission(model, joint)
        # A dead zone's stiffest gear counts as rigid: the compliance is the fit's.
        current = 1.0 / tr.stiffness if tr.stiffness > 0 and not tr.stiffest else 0.0
        c = current + float(p[0])
        if c <= 0:
            raise ValueError(f"joint {joint}: fitted compliance {c:.3g} rad/(N m) is not > 0")
        tr.stiffness, tr.stiffest = 1.0 / c, False

    return apply


register(Entry(
    name="joint_elasticity", channels=("camera", "link"), shows_in="camera",
    params=(Param("stiffness", "N m/rad", 0.0, note="> 0; fitted as compliance 1/k"),),
    draw=_drawer([2, 3], 1.5e4, 4e4, signed=False,
                 make=lambda j, m: HiddenEffect("joint_elasticity", j, m)),
    apply_hidden=lambda robot, h, axis: robot.effects.transmissions.append(
        TransmissionParams(joint=h.joint, stiffness=h.magnitude)),
    signatures={"camera": _elasticity_camera, "link": _elasticity_link}, prior=1.5,
    separated_by=lambda j: f"load joint {j} with different torques at the same angle",
    text="the joint's gear deflects with its torque"))
