r"""The truth library's registry: every form the detection sweep can hide, with its range.

A `TruthForm` says what a truth is (its `form`: "catalog" — the catalog's own
parameterization —, "independent" — another law for something the catalog can name —,
or "outside" — nothing in any catalog has that form), which catalog names count as
naming it right, the joints and the magnitude range it is drawn from (log-uniform) and
where that range comes from. `draw_truth` draws one (a `Truth`, JSON-able), `realize`
turns it into a robot file and the LeafSystems the station wires in (truths/twin.py).
"""

import dataclasses as dc
import math

import numpy as np

from cornerlab.truths import catalog_forms, robot_file


@dc.dataclass(frozen=True)
class TruthForm:
    name: str
    form: str  # "catalog" | "independent" | "outside"
    names: tuple  # catalog effect names that count as naming it (whole names)
    joints: tuple  # joints it is drawn on; (None,) for a robot-wide effect
    low: float  # magnitude range, log-uniform
    high: float
    unit: str
    signed: bool
    source: str  # where the range comes from
    # (name, joints) pairs: a cause of that name counts only on those joints (None: a
    # robot-wide cause, e.g. `inertial` of the tool body); other names: the truth's joint
    # (any joint when the truth is robot-wide).
    cause_joints: tuple = ()
    # The experiments on which the truth acts at all (empty: every one), with why.
    experiments: tuple = ()

    def accepts(self, effect_name: str) -> bool:
        return str(effect_name) in self.names

    def names_it(self, effect_name, cause_joint, truth_joint) -> bool:
        """Whether a cause (effect_name on cause_joint) names this truth (on truth_joint)."""
        if not self.accepts(effect_name):
            return False
        for name, joints in self.cause_joints:
            if name == str(effect_name):
                return cause_joint in joints
        if truth_joint is None or cause_joint is None:
            return True
        return int(cause_joint) == int(truth_joint)


FORMS = {f.name: f for f in [
    # --- catalog forms (truths/catalog_forms.py) ---
    TruthForm("friction", "catalog", ("friction",), (1, 2, 3), 0.3, 0.8, "relative", True,
              "cold or worn gears: 30-80 % off the identified map (thesis 4.1)"),
    # A gap in a gear whose link carries the joint's friction: where the motion reverses,
    # the friction holds the link while the motor crosses the gap, so the play closes by
    # the direction of motion (the lost-motion form) as much as by the gear torque's
    # sign. Both names are "a gear play of this width on this joint", as for the
    # independent lost-motion truth below.
    TruthForm("backlash", "catalog", ("backlash", "lost_motion"), (1,), 4e-4, 1.5e-3, "rad",
              False, "1.5-5 arcmin of gear play; axis 1, where the gear torque reverses"),
    TruthForm("joint_elasticity", "catalog", ("joint_elasticity",), (2, 3), 1.5e4, 4e4, "N m/rad",
              False, "8-15 Hz first resonance of axes 2-3 with the arm's inertia"),
    TruthForm("delay", "catalog", ("delay",), (None,), 2.0, 4.0, "samples", False,
              "2-4 samples (8-16 ms) of extra dead time in the reference path (a slower "
              "external-control link); within +-1 sample it is the drive's own dead time, "
              "which the diagnosis takes as the drive (drive_estimation.DRIVE_TOLERANCE)"),
    TruthForm("joint_offset", "catalog", ("joint_offset",), (2, 3), 4e-4, 2e-3, "rad", True,
              "encoder zero errors after a calibration: 0.02-0.1 deg"),
    TruthForm("link_length", "catalog", ("link_length",), (2, 4), 5e-4, 3e-3, "m", True,
              "machining and thermal growth of a 0.3-0.7 m link: 0.5-3 mm"),
    TruthForm("camera_registration", "catalog", ("camera_registration",), (None,), 3e-4, 1.5e-3,
              "m", False, "K610 frame registration: 0.3-1.5 mm and 0.5-2 mrad"),
    TruthForm("payload", "catalog", ("payload", "inertial"), (None,), 0.5, 3.0, "kg", False,
              "tools and grippers of 10-50 % of the IRB 1600-6's 6 kg rating",
              (("inertial", (None,)),)),
    TruthForm("hidden_integrator", "catalog", ("hidden_integrator",), (1, 2, 3), 3.0, 6.0,
              "Table 2.1 units", False, "the drive's residual integral, 2-4x its default; it "
              "acts only where Ki is below it: the PD sine (Ki = 0)",
              experiments=("sine",)),
    TruthForm("static_torque", "catalog", ("static_torque",), (2,), 5.0, 25.0, "N m", True,
              "a spring balancer's mis-set preload: 2-10 % of axis 2's gravity torque"),
    # --- independent truths: other laws for what the catalog can name ---
    TruthForm("lost_motion", "independent", ("backlash", "lost_motion"), (1, 2, 3), 3e-4,
              1.5e-3, "rad",
              False, "reducers' lost motion spec 1-3 arcmin, more when worn (gears.py)"),
    TruthForm("stiffening_gear", "independent", ("joint_elasticity",), (2, 3), 1.5e4, 4e4,
              "N m/rad", False, "k1 as joint_elasticity, stiffness doubling at 150 N m"),
    TruthForm("lugre_friction", "independent", ("friction",), (1, 2, 3), 0.3, 1.0, "relative",
              True, "LuGre levels 30-100 % off the map, 0.05-0.2 mrad pre-sliding"),
    TruthForm("warm_up_friction", "independent", ("friction",), (1, 2, 3), 60.0, 600.0, "s",
              False, "friction -20 % over the first 10 minutes of motion (torques.py)"),
    TruthForm("off_axis_payload", "independent", ("payload", "inertial"), (None,), 0.5, 3.0,
              "kg", False, "0.5-3 kg, 2-6 cm off the flange axis, own inertia (robot_file.py)",
              (("inertial", (None,)),)),
    TruthForm("heavier_link3", "independent", ("inertial", "payload", "static_torque"),
              (None,), 0.05, 0.25, "relative mass", False,
              "cables and a hose package: link 3 +5-25 %, centre of mass 1-4 cm out",
              (("inertial", (3,)), ("static_torque", (2, 3)))),
    TruthForm("fractional_delay", "independent", ("encoder_delay",), (None,), 0.5, 6.0,
              "plant steps",
              False, "a field bus and a measurement filter: 0.5-6 ms (sensors.py)"),
    TruthForm("torque_constant", "independent", ("torque_constant",), (1, 2, 3), 0.03, 0.15,
              "relative", True, "motor torque constants: +-3-15 % (magnet temperature, data "
              "sheet tolerance)"),
    TruthForm("twist_error", "independent", ("dh_twist",), (2, 3), 2e-4, 1e-3, "rad",
              True, "axis parallelism tolerances 0.1-1 mrad (calibration studies)"),
    TruthForm("tool_point_offset", "independent", ("tool_point",), (None,), 5e-4, 3e-3, "m", False,
              "a 3-D printed tracker's print and mounting tolerance, 0.5-3 mm per axis"),
    # --- outside every catalog ---
    TruthForm("ripple_torque", "outside", (), (1, 2, 3), 0.3, 2.0, "N m", False,
              "cogging + ripple once per motor revolution, 0.5-2 % of rated torque"),
    TruthForm("drifting_torque_offset", "outside", (), (1, 2, 3), 1.0, 6.0, "N m", True,
              "current-sensor offset drift 0.2-1 % of full scale while warming"),
    TruthForm("eccentric_encoder", "outside", (), (1, 2, 3), 2e-5, 1.5e-4, "rad", False,
              "resolver accuracy 4-20 arcmin on the motor, once per revolution"),
]}
NULL = "none"


@dc.dataclass
class Truth:
    """One drawn truth (JSON-able). name NULL: a run with nothing hidden."""

    name: str
    joint: int | None = None
    magnitude: float = 0.0
    extra: dict = dc.field(default_factory=dict)  # phases, directions, vectors

    @property
    def spec(self) -> TruthForm | None:
        return FORMS.get(self.name)

    @property
    def form(self) -> str:
        return "null" if self.name == NULL else self.spec.form

    def to_json(self) -> dict:
        return {"name": self.name, "form": self.form, "joint": self.joint,
                "magnitude": float(self.magnitude), "extra": self.extra}

    @staticmethod
    def from_json(d) -> "Truth":
        return Truth(d["name"], d["joint"], float(d["magnitude"]), dict(d.get("extra", {})))


def draw_truth(name, rng) -> Truth:
    """A truth of form `name` with its joint and magnitude drawn (log-uniform)."""
    if name == NULL:
        return Truth(NULL)
    if name not in FORMS:
        raise ValueError(f"unknown truth {name!r}; known: {', '.join(FORMS)}, {NULL}")
    f = FORMS[name]
    joint = f.joints[int(rng.integers(len(f.joints)))]
    magnitude = math.exp(rng.uniform(math.log(f.low), math.log(f.high)))
    if f.signed:
        magnitude *= float(rng.choice([-1.0, 1.0]))
    extra = {"phase": float(rng.uniform(0, 2 * math.pi)),
             "signs": [float(s) for s in rng.choice([-1.0, 1.0], 3)],
             "unit": [float(u) for u in rng.uniform(0.0, 1.0, 3)]}
    return Truth(name, joint if joint is None else int(joint), float(magnitude), extra)


@dc.dataclass
class Realization:
    """What a truth does to the lab twin's robot (truths/twin.py wires it)."""

    encoders: list = dc.field(default_factory=list)  # (builder, port, env) -> port
    actuation: list = dc.field(default_factory=list)  # (builder, port, env) -> port
    # Catalog parameter names and the values a right diagnosis reports (for calibration).
    expected: dict = dc.field(default_factory=dict)


def realize(truth: Truth, robot, env) -> Realization:
    """Apply `truth` to `robot` (a RobotParams copy, edited in place) and return the systems.

    env: a TwinEnvironment (truths/twin.py): n, plant step h, the start q0 and tau0, the
    drive's default hidden Ki and the experiment's duration.
    """
    from cornerlab.truths import gears, sensors, torques

    r = Realization()
    name, j, m, x = truth.name, truth.joint, truth.magnitude, truth.extra
    n, h = env.n, env.plant_step
    gear = robot.joints[j - 1].gear_ratio if j else 1.0
    if name == NULL:
        return r
    # catalog forms
    if name == "friction":
        catalog_forms.friction_levels(robot, j, m)
        r.expected = {"relative_level_change": m}
    elif name == "backlash":
        catalog_forms.backlash(robot, j, m)
        r.expected = {"backlash": m, "lost_motion": m}
    elif name == "joint_elasticity":
        catalog_forms.joint_elasticity(robot, j, m)
        r.expected = {"compliance": 1.0 / m}
    elif name == "delay":
        truth.magnitude = float(round(m))
        catalog_forms.reference_delay(robot, j, m)
        r.expected = {"extra_delay_samples": truth.magnitude}
    elif name == "joint_offset":
        catalog_forms.joint_offset(robot, j, m)
        r.expected = {"zero_offset": m}
    elif name == "link_length":
        catalog_forms.link_length(robot, j, m)
        r.expected = {"a_delta" if robot.joints[j - 1].a != 0.0 else "d_delta": m}
    elif name == "camera_registration":
        values = catalog_forms.camera_registration(robot, j, m, np.random.default_rng(
            int(1e6 * x["phase"])))
        r.expected = dict(zip(["tx", "ty", "tz", "roll", "pitch", "yaw"], values, strict=True))
    elif name == "payload":
        catalog_forms.tool_mass(robot, j, m)
        r.expected = {"mass_delta": m, "m_delta": m}
    elif name == "hidden_integrator":
        catalog_forms.hidden_integrator(robot, j, m, env.default_hidden_ki)
        r.expected = {"hidden_ki": m}
    elif name == "static_torque":
        catalog_forms.balancer_torque(robot, j, m)
        r.expected = {"sin_amplitude": m}
    # independent truths
    elif name == "lost_motion":
        r.encoders.append(lambda b, port, e: _chain(b, port, gears.LostMotion(n, j, m, h)))
        r.expected = {"backlash": m, "lost_motion": m}
    elif name == "stiffening_gear":
        tau_s = 150.0
        k3 = m**3 / (3.0 * tau_s**2)
        motor = robot.joints[j - 1].gear_ratio ** 2 * robot.joints[j - 1].rotor_inertia
        damping = 2.0 * (0.05 + 0.15 * x["unit"][0]) * math.sqrt(m * motor)
        x0 = gears.stiffening_gear_deflection(env.tau0[j - 1], m, k3)
        robot.joints[j - 1].zero_offset -= x0  # the link hangs x0 behind the encoder
        robot.joints[j - 1].rotor_inertia = 0.0  # the motor's inertia is the gear's
        made = {}

        def gear_system(b):
            # One system per diagram in both chains (the station builds them in either
            # order); the builder is kept so that its id stays its own.
            if id(b) not in made:
                system = b.AddSystem(gears.StiffeningGear(n, j, m, k3, damping, motor, h, x0))
                b.Connect(b.GetSubsystemByName("plant").get_state_output_port(),
                          system.robot_state)
                made[id(b)] = (b, system)
            return made[id(b)][1]

        def encoder(b, port, e):
            # The links come from the plant's state (a run hides one truth: nothing is
            # before this in the encoder chain).
            return gear_system(b).output

        def actuation(b, port, e):
            system = gear_system(b)
            b.Connect(port, system.torque)
            return system.actuation
        r.encoders.append(encoder)
        r.actuation.append(actuation)
    elif name in ("lugre_friction", "warm_up_friction"):
        nominal = robot.friction[j - 1]
        robot.friction[j - 1] = type(nominal)(**{
            **dc.asdict(nominal), **{k: 0.0 for k in nominal.LEVELS}})
        if name == "lugre_friction":
            presliding = 5e-5 * 4.0 ** x["unit"][0]  # 0.05-0.2 mrad
            system = torques.LuGreFriction(n, j, nominal, 1.0 + m, presliding, h)
            r.expected = {"relative_level_change": m}
        else:
            system = torques.WarmUpFriction(n, j, nominal, m)
            mid = torques.warm_up_factor(m + 0.5 * env.duration)
            r.expected = {"relative_level_change": mid - 1.0}
        r.actuation.append(torques.add_to_actuation(system))
    elif name == "off_axis_payload":
        u = x["unit"]
        radial = 0.02 + 0.04 * u[0]
        com = [radial * math.cos(x["phase"]), radial * math.sin(x["phase"]), 0.03 + 0.05 * u[1]]
        robot_file.add_off_axis_payload(robot, m, com, 0.02 + 0.03 * u[2])
        r.expected = {"mass_delta": m, "m_delta": m}
    elif name == "heavier_link3":
        shift = [0.01 + 0.03 * x["unit"][0], 0.0, 0.0]  # along the forearm (DH x3)
        r.expected = {"m_delta": robot.links[2].mass * m}
        robot_file.make_link_heavier(robot, 3, 1.0 + m, shift)
    elif name == "fractional_delay":
        r.encoders.append(lambda b, port, e: _chain(b, port, sensors.FractionalDelay(
            n, m, h, initial=e.q0)))
        r.expected = {"encoder_delay": m * h}  # s
    elif name == "torque_constant":
        k = np.ones(n)
        k[j - 1] = 1.0 + m

        def gain(b, port, e):
            from pydrake.systems.primitives import Gain

            system = b.AddNamedSystem("torque_constant", Gain(k))
            b.Connect(port, system.get_input_port())
            return system.get_output_port()
        r.actuation.append(gain)
        r.expected = {"torque_constant": 1.0 + m}
    elif name == "twist_error":
        robot_file.add_twist_error(robot, j, m)
        r.expected = {"alpha_delta": m}
    elif name == "tool_point_offset":
        offset = [m * s for s in x["signs"]]
        robot_file.move_tool_point(robot, offset)
        r.expected = dict(zip(["tx_delta", "ty_delta", "tz_delta"], offset, strict=True))
    # outside every catalog
    elif name == "ripple_torque":
        r.actuation.append(torques.add_to_actuation(torques.RippleTorque(
            n, j, m, gear, x["phase"])))
    elif name == "drifting_torque_offset":
        tau_drift = 2.0 + 8.0 * x["unit"][0]
        r.actuation.append(torques.add_to_actuation(torques.DriftingTorqueOffset(
            n, j, m, tau_drift)))
    elif name == "eccentric_encoder":
        r.encoders.append(lambda b, port, e: _chain(b, port, sensors.EccentricEncoder(
            n, j, m, gear, x["phase"])))
    else:
        raise ValueError(f"truth {name!r} has no realization")
    return r


def _chain(builder, port, system):
    builder.AddSystem(system)
    builder.Connect(port, system.input)
    return system.output
