"""The truth library against closed forms, and its separation from the diagnosis."""

import ast
import math
from pathlib import Path

import numpy as np
import pytest

from cornerlab.models.robot_params import JointFriction, load_robot
from cornerlab.truths import gears, library, robot_file, sensors, torques

ROOT = Path(__file__).resolve().parent.parent
N = 6
H = 0.001008  # the station's plant step


def _friction():
    return JointFriction(coulomb_pos=0.75, coulomb_neg=0.64, static_pos=0.98, static_neg=0.84,
                         stribeck_velocity_pos=0.15, stribeck_velocity_neg=0.12,
                         viscous_pos=0.92, viscous_neg=0.81, smoothing_velocity=0.001)


def _force(system, q, v, t=0.0, context=None):
    context = context or system.CreateDefaultContext()
    context.SetTime(t)
    x = np.zeros(2 * N)
    x[system.j], x[N + system.j] = q, v
    system.robot_state.FixValue(context, x)
    out = system.generalized_force.Eval(context)
    assert np.count_nonzero(out[np.arange(N) != system.j]) == 0  # one joint only
    return out[system.j], context


def _module_file(module):
    """cornerlab.a.b -> ROOT/a/b.py or ROOT/a/b/__init__.py (None outside cornerlab)."""
    parts = module.split(".")
    if parts[0] != "cornerlab":
        return None
    base = ROOT.joinpath(*parts[1:])
    for path in (base.with_suffix(".py"), base / "__init__.py"):
        if path.is_file():
            return path
    return None


def _imports(path, module):
    """Every module `path` imports, at the top or inside functions (absolute names)."""
    package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")
                anchor = anchor[:len(anchor) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            out += [base] + [f"{base}.{a.name}" for a in node.names]
    return out


def test_the_diagnosis_never_imports_the_truths():
    """Everything the diagnosis and its catalog can load (diagnose.py, catalog.py and the
    catalog's extension modules, followed through every import, lazy ones included)
    stays clear of cornerlab.truths. (Drivers that make lab data with the truths and then
    diagnose it, e.g. README example scripts, may import both; the diagnosis may not.)"""
    catalog = ROOT / "diagnosis" / "catalog.py"
    extensions = []
    for node in ast.walk(ast.parse(catalog.read_text(encoding="utf-8"))):
        targets = getattr(node, "targets", None) or [getattr(node, "target", None)]
        if any(getattr(t, "id", "") == "EXTENSION_MODULES" for t in targets if t is not None):
            extensions = [e.value for e in node.value.elts]
    todo = ["cornerlab.diagnosis.diagnose", "cornerlab.diagnosis.catalog", *extensions]
    seen = {}
    while todo:
        module = todo.pop()
        path = _module_file(module)
        if path is None or module in seen:
            continue
        seen[module] = path
        for name in _imports(path, module):
            assert "truths" not in name.split("."), f"{path.relative_to(ROOT)} imports {name}"
            todo.append(name)
    assert "cornerlab.diagnosis.catalog" in seen and len(seen) >= 10, sorted(seen)


def test_ripple_torque_amplitude_and_period():
    A, c, phi = 1.3, 120.0, 0.4
    system = torques.RippleTorque(N, 1, A, c, phi)
    qs = np.linspace(0.1, 0.1 + 2 * math.pi / c, 401)
    tau = np.array([_force(system, q, 0.2)[0] for q in qs])
    np.testing.assert_allclose(tau, A * np.sin(c * qs + phi), atol=1e-12)
    assert np.max(tau) == pytest.approx(A, rel=1e-4)  # amplitude (grid of 400 per period)
    assert tau[0] == pytest.approx(tau[-1], abs=1e-9)  # one period in joint angle 2 pi / c


def test_drifting_offset_time_constant():
    system = torques.DriftingTorqueOffset(N, 2, 4.0, 5.0)
    assert _force(system, 0.3, 0.0, t=0.0)[0] == 0.0
    assert _force(system, 0.3, 0.0, t=5.0)[0] == pytest.approx(4.0 * (1 - math.exp(-1)), 1e-12)
    assert _force(system, 0.3, 0.0, t=1e3)[0] == pytest.approx(4.0, 1e-12)


@pytest.mark.parametrize("v", [-0.4, -0.05, 0.02, 0.1, 0.6])
def test_lugre_steady_state_is_the_stribeck_curve(v):
    f = _friction()
    scale = 1.5
    system = torques.LuGreFriction(N, 3, f, scale, presliding=1e-4, period=H)
    _, context = _force(system, 0.0, v)
    for _ in range(3000):  # 3 s: far past g / (sigma0 |v|)
        context.SetDiscreteState(system.EvalUniquePeriodicDiscreteUpdate(context).value())
    fc, fs, vs, b = ((f.coulomb_pos, f.static_pos, f.stribeck_velocity_pos, f.viscous_pos)
                     if v > 0 else (f.coulomb_neg, f.static_neg, f.stribeck_velocity_neg,
                                    f.viscous_neg))
    stribeck = scale * ((fc + (fs - fc) * math.exp(-(v / vs) ** 2)) * np.sign(v) + b * v)
    assert -_force(system, 0.0, v, context=context)[0] == pytest.approx(stribeck, rel=1e-9)


def test_lugre_presliding_is_a_spring():
    """From rest, a displacement far below g / sigma0 meets the bristle stiffness sigma0."""
    f = _friction()
    system = torques.LuGreFriction(N, 1, f, 1.0, presliding=1e-4, period=H)
    v = 1e-4  # rad/s: 10 steps move 1e-6 rad, 1 % of the pre-sliding displacement
    _, context = _force(system, 0.0, v)
    for _ in range(10):
        context.SetDiscreteState(system.EvalUniquePeriodicDiscreteUpdate(context).value())
    z = context.get_discrete_state().get_value()[0]
    assert z == pytest.approx(10 * H * v, rel=0.02)  # z follows the displacement
    sigma0 = 0.5 * (f.coulomb_pos + f.coulomb_neg) / 1e-4
    assert -_force(system, 0.0, v, context=context)[0] == pytest.approx(
        sigma0 * z + f.viscous_pos * v, rel=1e-9)


def test_warm_up_friction_falls_twenty_percent_in_ten_minutes():
    assert torques.warm_up_factor(0.0) == 1.0
    assert torques.warm_up_factor(600.0) == pytest.approx(0.8, abs=1e-12)
    assert 0.8 < torques.warm_up_factor(300.0) < 0.9
    f = _friction()
    system = torques.WarmUpFriction(N, 2, f, elapsed=600.0)
    from cornerlab.systems.robot_friction import joint_friction_torque

    v = 0.3
    expected = -0.8 * joint_friction_torque(f, np.array([v]))[0]
    assert _force(system, 0.0, v, t=0.0)[0] == pytest.approx(expected, rel=1e-12)


def _step_filter(system, context, values, port=None):
    out = []
    port = port or system.input
    for q in values:
        x = np.zeros(N)
        x[0] = q
        port.FixValue(context, x)
        out.append(system.output.Eval(context)[0])
        context.SetDiscreteState(system.EvalUniquePeriodicDiscreteUpdate(context).value())
    return np.array(out)


def test_lost_motion_hysteresis_width():
    b = 1e-3
    system = gears.LostMotion(N, 1, b, H)
    context = system.CreateDefaultContext()
    t = np.arange(0, 4.0, H)
    link = 0.01 * np.sin(2 * np.pi * 0.5 * t)  # 10 mrad >> b
    gap = _step_filter(system, context, link) - link
    assert gap.min() == pytest.approx(-b / 2, abs=1e-12)
    assert gap.max() == pytest.approx(b / 2, abs=1e-12)
    # After the first maximum the gap closes on the other flank after the link moved b
    k_max = int(np.argmax(link[:int(1.5 / H)]))
    after = slice(k_max, k_max + int(0.5 / H))
    moved = link[k_max] - link[after]
    inside = moved < b
    np.testing.assert_allclose(gap[after][inside], b / 2 - moved[inside], atol=1e-12)
    assert np.all(gap[after][moved >= b] == pytest.approx(-b / 2, abs=1e-12))


def test_stiffening_gear_statics_and_step_response():
    """Statics against brentq; a small torque step on the motor with the link held is the
    damped oscillator J_m x'' + d x' + k1 x = tau in closed form (within 1 % of tau/k1:
    backward Euler at h = 1e-5 s, omega h = 7e-4)."""
    k1, tau_s, j_m, zeta = 2e4, 150.0, 4.5, 0.1
    k3 = k1**3 / (3 * tau_s**2)
    x = gears.stiffening_gear_deflection(300.0, k1, k3)
    assert k1 * x + k3 * x**3 == pytest.approx(300.0, rel=1e-10)
    from scipy.optimize import brentq

    assert x == pytest.approx(brentq(lambda y: k1 * y + k3 * y**3 - 300.0, 0, 1), rel=1e-10)
    assert x < 300.0 / k1  # it stiffens
    d = 2 * zeta * math.sqrt(k1 * j_m)
    omega = math.sqrt(k1 / j_m)
    omega_d = omega * math.sqrt(1 - zeta**2)
    h, tau = 1e-5, 2.0  # 0.1 mrad: k3 x^2 is 6e-5 of k1
    t = np.arange(1, int(0.2 / h) + 1) * h
    state, xs = (0.0, 0.0), []
    for _ in t:
        state = gears.stiffening_gear_step(*state, 0.0, tau, k1, k3, d, j_m, h)
        xs.append(state[0])
    closed = tau / k1 * (1 - np.exp(-zeta * omega * t) * (
        np.cos(omega_d * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(omega_d * t)))
    np.testing.assert_allclose(xs, closed, atol=0.01 * tau / k1)
    assert max(xs) > 1.5 * tau / k1  # it overshoots: the motor's inertia is there


def test_stiffening_gear_system_steps_the_law_and_drives_the_link():
    k1, k3, d, j_m, x0 = 2e4, 1e8, 60.0, 4.5, 1e-3
    system = gears.StiffeningGear(N, 2, k1, k3, d, j_m, H, x0)
    context = system.CreateDefaultContext()
    state = np.zeros(2 * N)
    state[1], state[N + 1] = 0.3, 0.05  # link 2's angle and velocity
    system.robot_state.FixValue(context, state)
    command = np.arange(1.0, N + 1)
    system.torque.FixValue(context, command)
    x, v_m = x0, 0.0
    for _ in range(50):
        x, v_m = gears.stiffening_gear_step(x, v_m, 0.05, command[1], k1, k3, d, j_m, H)
        context.SetDiscreteState(system.EvalUniquePeriodicDiscreteUpdate(context).value())
    np.testing.assert_allclose(context.get_discrete_state().get_value(), [x, v_m], rtol=1e-12)
    encoder = system.output.Eval(context)
    assert encoder[1] == pytest.approx(0.3 + x - x0, rel=1e-12)
    actuation = system.actuation.Eval(context)
    assert actuation[1] == pytest.approx(k1 * x + k3 * x**3 + d * (v_m - 0.05), rel=1e-12)
    np.testing.assert_array_equal(np.delete(actuation, 1), np.delete(command, 1))
    with pytest.raises(ValueError, match="motor inertia > 0"):
        gears.StiffeningGear(N, 2, k1, k3, d, 0.0, H)


def test_a_soft_stiffening_gear_on_axis_2_runs_stably(tmp_path):
    """Seed 13's case 89 (k1 = 1.73e4 N m/rad on joint 2, a sine) stopped with joint 2's
    tracking error over 0.05 rad at 1.5 s before the gear had the motor's inertia."""
    import json

    from cornerlab.diagnosis.experiments import ExperimentConfig
    from cornerlab.sweeps.detection import DetectionSweepConfig, draw_case
    from cornerlab.truths.twin import make_truth_run

    case = draw_case(DetectionSweepConfig(seed=13), 89)
    truth = library.Truth.from_json(case["truth"])
    assert (truth.name, truth.joint) == ("stiffening_gear", 2)
    assert truth.magnitude == pytest.approx(1.73e4, rel=0.01)
    make_truth_run(case["experiment"], truth, tmp_path, seed=case["seed"],
                   experiment_config=ExperimentConfig(duration=3.0), overwrite=True)
    sealed = json.loads((tmp_path / "truth.sealed.json").read_text())
    assert sealed["complete"], sealed.get("stop_reason")


def test_encoder_quantization_and_eccentricity():
    lsb = sensors.SensorRealism().encoder_lsb([120.0] * N)
    assert lsb[0] == pytest.approx(2 * math.pi / (2**16 * 120))
    system = sensors.EncoderQuantization(N, lsb)
    context = system.CreateDefaultContext()
    q = np.random.default_rng(3).uniform(-2, 2, N)
    system.input.FixValue(context, q)
    out = system.output.Eval(context)
    np.testing.assert_allclose(np.round(out / lsb), out / lsb, atol=1e-6)
    assert np.all(np.abs(out - q) <= lsb / 2 + 1e-15)
    ecc = sensors.EccentricEncoder(N, 2, 1e-4, 120.0, 0.3)
    context = ecc.CreateDefaultContext()
    ecc.input.FixValue(context, q)
    err = ecc.output.Eval(context) - q
    assert err[1] == pytest.approx(1e-4 * math.sin(120.0 * q[1] + 0.3), rel=1e-9)
    assert np.count_nonzero(err) == 1


@pytest.mark.parametrize("delay", [0.0, 1.0, 1.5, 3.25])
def test_fractional_delay_on_a_ramp(delay):
    system = sensors.FractionalDelay(N, delay, H, initial=np.zeros(N))
    context = system.CreateDefaultContext()
    t = np.arange(200) * H
    out = _step_filter(system, context, 0.2 * t)
    k0 = int(math.ceil(delay)) + 1  # after the history fills
    np.testing.assert_allclose(out[k0:], 0.2 * (t[k0:] - delay * H), atol=1e-15)


def test_payload_combination_matches_drakes_spatial_inertia():
    from pydrake.multibody.tree import RotationalInertia, SpatialInertia

    robot = load_robot("irb1600")
    tool = robot.tool
    m0, c0, I0 = tool.mass, np.array(tool.com), robot_file.inertia_matrix(tool.inertia)
    com, r = np.array([0.04, -0.02, 0.06]), 0.03
    robot_file.add_off_axis_payload(robot, 2.0, com, r)
    # Drake: each body's spatial inertia about the flange origin, summed.
    def about_flange(m, c, I_c):
        return SpatialInertia.MakeFromCentralInertia(m, c, RotationalInertia(
            *np.diag(I_c), I_c[0, 1], I_c[0, 2], I_c[1, 2]))

    total = about_flange(m0, c0, I0)
    total += about_flange(2.0, com, 2.0 * r * r * np.eye(3))
    assert robot.tool.mass == pytest.approx(total.get_mass())
    np.testing.assert_allclose(robot.tool.com, total.get_com(), atol=1e-12)
    central = total.Shift(total.get_com()).CalcRotationalInertia().CopyToFullMatrix3()
    np.testing.assert_allclose(robot_file.inertia_matrix(robot.tool.inertia), central,
                               atol=1e-12)


def test_every_truth_draws_in_its_range_and_realizes():
    from cornerlab.truths.twin import TwinEnvironment

    belief = load_robot("irb1600")
    env = TwinEnvironment(N, H, np.zeros(N), np.full(N, 50.0), [1.8, 1.4, 0.5, 0.2, 0.28, 0.22],
                          3.0)
    rng = np.random.default_rng(11)
    for name, form in library.FORMS.items():
        for _ in range(5):
            truth = library.draw_truth(name, rng)
            assert form.low <= abs(truth.magnitude) <= form.high, name
            assert truth.joint in form.joints
            assert form.source and form.form in ("catalog", "independent", "outside")
            robot = belief.copy()
            real = library.realize(truth, robot, env)
            changed = robot != belief or real.encoders or real.actuation
            assert changed, f"{name} changes nothing"
            assert library.Truth.from_json(truth.to_json()) == truth
    assert library.realize(library.draw_truth(library.NULL, rng), belief.copy(), env).expected \
        == {}


def _constant_velocity_run(**station_options):
    """4 s of joints 1-3 at constant speed through the station, the chains wired in."""
    from cornerlab.diagnosis.experiments import ExperimentConfig, experiment_reference
    from cornerlab.diagrams.experiment import run_reference
    from cornerlab.diagrams.station import StationConfig

    belief = load_robot("irb1600")
    config = ExperimentConfig(duration=4.0, speed=[0.1, 0.1, -0.1])
    reference, gains = experiment_reference("constant-velocity", belief, config)
    station = StationConfig()
    for name, values in gains.items():
        setattr(station.axis, name, list(values))
    result = run_reference(belief, reference, station, **station_options)
    assert result.complete, result.stop_reason
    return result


def _fit_sine(x, y, c):
    """Amplitude and phase of y ~ a sin(c x) + b cos(c x) + const."""
    X = np.column_stack([np.sin(c * x), np.cos(c * x), np.ones_like(x)])
    (a, b, _), *_ = np.linalg.lstsq(X, y, rcond=None)
    return math.hypot(a, b), math.atan2(b, a)


def test_eccentric_encoder_in_the_loop():
    """The logged encoder minus the true joint is the encoder's error A sin(c q + phi)."""
    A, c, phi = 1e-4, 40.0, 0.7

    def chain(builder, port):
        system = builder.AddSystem(sensors.EccentricEncoder(N, 1, A, c, phi))
        builder.Connect(port, system.input)
        return system.output

    result = _constant_velocity_run(encoder_chain=chain)
    q_true = result.true_state["q_true_1"]
    q_log = result.axis["q_1"]
    k = min(len(q_true), len(q_log))
    # The encoder is read within a plant step (1.008 ms) of the state log's sample: a
    # velocity term v dt takes that up; the rest is the encoder's error.
    v = result.true_state["v_true_1"][:k]
    err = q_log[:k] - q_true[:k]
    X = np.column_stack([np.sin(c * q_true[:k]), np.cos(c * q_true[:k]), v])
    (a, b, dt), *_ = np.linalg.lstsq(X, err, rcond=None)
    assert math.hypot(a, b) == pytest.approx(A, rel=0.02)
    assert math.atan2(b, a) == pytest.approx(phi, abs=0.02)
    assert abs(dt) <= 1.01 * H
    lsb = 2 * math.pi / (2**16 * 120)  # what is left: less than the quantization a lab adds
    assert np.std(err - X @ [a, b, dt]) < lsb


def test_ripple_torque_in_the_loop_is_cancelled_by_the_drive():
    """At slow constant speed the position loop holds the joint: the drive's command
    differs from the ripple-free run by minus the ripple, A sin(c q + phi)."""
    A, c, phi = 2.0, 30.0, 0.3  # 0.1 rad/s x 30 = 0.48 Hz, far inside the loop bandwidth
    plain = _constant_velocity_run()
    rippled = _constant_velocity_run(actuation_chain=lambda b, port: torques.add_to_actuation(
        torques.RippleTorque(N, 1, A, c, phi))(b, port, None))
    q = rippled.true_state["q_true_1"]
    k = min(len(q), len(plain.axis["tau_1"]))
    moving = np.abs(rippled.true_state["v_true_1"][:k]) > 0.09  # the constant-speed parts
    d_tau = rippled.axis["tau_1"][:k] - plain.axis["tau_1"][:k]
    amplitude, phase = _fit_sine(q[:k][moving], -d_tau[moving], c)
    assert amplitude == pytest.approx(A, rel=0.05)  # 1.3 % measured: the loop at 0.48 Hz
    assert abs(math.remainder(phase - phi, 2 * math.pi)) < 0.05


@pytest.fixture(scope="module")
def plain_run():
    return _constant_velocity_run()


def test_torque_constant_error_in_the_loop(plain_run):
    """A drive whose torque is k x the command: the loop asks for 1/k of the torque."""
    truth = library.Truth("torque_constant", 2, 0.1)
    from cornerlab.truths.twin import TwinEnvironment

    env = TwinEnvironment(N, H, np.zeros(N), np.zeros(N), [0.0] * N, 4.0)
    real = library.realize(truth, load_robot("irb1600"), env)
    strong = _constant_velocity_run(actuation_chain=lambda b, port: real.actuation[0](b, port, env))
    tau, tau_k = plain_run.axis["tau_2"], strong.axis["tau_2"]
    settled = slice(50, None)  # after the first 0.2 s
    ratio = np.median(tau_k[settled] / tau[settled])
    assert ratio == pytest.approx(1 / 1.1, rel=2e-3)  # axis 2 carries ~ 300 N m of gravity


def test_tool_point_and_twist_reach_the_plant():
    """The robot-file truths move the tool point the plant (the lab twin's robot) reports:
    a tracked-point offset by R_flange offset; a twist error of joint 3 as the DH chain
    with that alpha says."""
    from cornerlab.kinematics.forward import dh_frames, forward_points, plant_points
    from cornerlab.models.robot_plant import make_robot_plant

    belief = load_robot("irb1600")
    q = np.array([0.2, 1.0, 0.6, 0.1, -1.9, 0.3])
    base = plant_points(make_robot_plant(belief), q)["tool"]
    moved = belief.copy()
    offset = np.array([1e-3, -2e-3, 0.5e-3])
    robot_file.move_tool_point(moved, offset)
    R_flange = dh_frames(belief, q)[-1][:3, :3]
    np.testing.assert_allclose(plant_points(make_robot_plant(moved), q)["tool"] - base,
                               R_flange @ offset, atol=1e-12)
    twisted = belief.copy()
    robot_file.add_twist_error(twisted, 3, 5e-4)
    tool = plant_points(make_robot_plant(twisted), q)["tool"]
    np.testing.assert_allclose(tool, forward_points(twisted, q)["tool"], atol=1e-12)
    assert 1e-5 < np.linalg.norm(tool - base) < 5e-4 * 1.5  # 0.5 mrad over < 1.5 m
