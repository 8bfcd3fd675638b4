"""The IRB 1600 parameter file against the thesis' printed tables (Tables 2.2, 3.1, 4.2)."""

import numpy as np
import pytest

from cornerlab.models.robot_params import default_robot, load_robot, save_robot

# Thesis Table 2.2 (rad, rad/s).
TABLE_2_2 = [(-1.9199, 1.9199, 2.6180), (-1.0996, 2.3736, 2.7925), (-4.1015, 0.9599, 2.9671),
             (-3.4907, 3.4907, 5.5851), (-2.0071, 2.0071, 6.9813), (-6.9813, 6.9813, 8.0285)]
# Table 3.1: d, a, alpha, theta offset.
TABLE_3_1 = [(0.4865, 0.15, -np.pi / 2, 0.0), (0.0, 0.475, 0.0, -np.pi / 2),
             (0.0, 0.0, -np.pi / 2, 0.0), (0.600, 0.0, np.pi / 2, 0.0),
             (0.0, 0.0, np.pi / 2, np.pi), (0.065, 0.0, 0.0, 0.0)]
# Table 4.2 (kg, m): r_{i-1,ci}, from the origin of frame i-1 to the centre of mass.
MASSES = [104.3934, 20.4525, 50.5887]
R_PREV_COM = [[0.052, -0.3433, -0.0119], [0.2019, -0.0002, -0.1828], [0.0968, 0.0111, 0.0153]]
# Where the link's DH frame sits, seen from frame i-1 in frame i: r_{0,1}, r_{1,2} of
# eqs 4.37-4.38; DH frame 3 sits at the elbow, frame 2's origin (a3 = 0 in Table 3.1; the
# 3-DOF model's r_{2,3} = [a3, 0, 0] of eq 4.39 is the wrist centre instead).
DH_ORIGIN_FROM_PREV = [[0.15, -0.4865, 0.0], [0.475, 0.0, 0.0], [0.0, 0.0, 0.0]]
# Eqs 4.40-4.42 as printed.
I_PRINTED = [
    [[1077815.9, 1939.4, 24207.0], [1939.4, 1010823.7, -13131.7], [24207.0, -13131.7, 225407.6]],
    [[688775026.5, -2153417.8, -83961.2], [-2153417.8, 52950060.9, -48598551.6],
     [-83961.2, -48598551.6, 703024081.4]],
    [[249444.6, 0.0, 0.0], [0.0, 305986.7, -0.1], [0.0, -0.1, 388391.5]],
]
UNIT = [1e-6, 1e-9, 1e-6]  # kg mm^2, g mm^2, kg mm^2: the resolution in models/irb1600.yaml
# 3-DOF frame 3 (x along the forearm) -> DH frame 3: x' = z3, y' = -x3, z' = -y3.
R_PLANAR_TO_DH = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])


def _tensor(inertia6):
    ixx, iyy, izz, ixy, ixz, iyz = inertia6
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


def test_limits_equal_table_2_2():
    for joint, (lo, hi, vmax) in zip(default_robot().joints, TABLE_2_2, strict=True):
        assert joint.position_limits == [lo, hi]
        assert joint.velocity_limit == vmax


def test_limits_in_the_plant_equal_table_2_2():
    from cornerlab.models.robot_plant import make_robot_plant

    model = make_robot_plant(default_robot())
    for joint, (lo, hi, vmax) in zip(model.joints, TABLE_2_2, strict=True):
        assert joint.position_lower_limits()[0] == lo and joint.position_upper_limits()[0] == hi
        assert joint.velocity_upper_limits()[0] == vmax


def test_dh_table_equals_table_3_1():
    for joint, (d, a, alpha, offset) in zip(default_robot().joints, TABLE_3_1, strict=True):
        assert (joint.d, joint.a, joint.alpha, joint.theta_offset) == pytest.approx(
            (d, a, alpha, offset), abs=1e-15)
        assert joint.sign == 1.0 and joint.zero_offset == 0.0


def test_links_1_to_3_are_table_4_2_converted():
    links = default_robot().links
    for i in range(3):
        assert links[i].mass == MASSES[i]
        com_prev_frame = np.subtract(R_PREV_COM[i], DH_ORIGIN_FROM_PREV[i])
        inertia = np.array(I_PRINTED[i]) * UNIT[i]
        if i == 2:  # link 3 is given in the 3-DOF model's frame
            com_prev_frame = R_PLANAR_TO_DH @ com_prev_frame
            inertia = R_PLANAR_TO_DH @ inertia @ R_PLANAR_TO_DH.T
            inertia[np.abs(inertia) < 1e-6] = 0.0  # the printed -0.1 g... entries
        np.testing.assert_allclose(links[i].com, com_prev_frame, atol=1e-12)
        np.testing.assert_allclose(_tensor(links[i].inertia), inertia, atol=1e-9)


def test_inertia_unit_resolution_is_physical():
    """Radius of gyration sqrt(I/m) of each of links 1-3 lies between 2 cm and the link's
    reach (0.5 m); the other unit reading violates it for every link."""
    for i in range(3):
        eig = np.linalg.eigvalsh(np.array(I_PRINTED[i]))
        for unit, plausible in ((UNIT[i], True), (1e-6 if UNIT[i] == 1e-9 else 1e-9, False)):
            radius = np.sqrt(eig * unit / MASSES[i])
            inside = np.all((radius > 0.02) & (radius < 0.5))
            assert inside == plausible, (i + 1, unit, radius)
        # Triangle inequality of a physical inertia (principal moments).
        assert eig.min() > 0 and eig[0] + eig[1] >= eig[2]


def test_variant_from_a_parameter_file(tmp_path):
    """Link lengths, joint zero offsets, masses, payload and tool: a file, no XML."""
    from cornerlab.kinematics.forward import forward_points

    params = default_robot()
    params.joints[1].a += 0.002
    params.joints[2].zero_offset = 1e-3
    params.links[2].mass *= 1.1
    params.tool.mass = 2.0  # a payload
    params.tool.tracked_point = [0.0, 0.01, 0.08]
    save_robot(params, tmp_path / "variant.yaml")
    variant = load_robot(tmp_path / "variant.yaml")
    assert variant == params
    q = np.array([0.1, 0.9, 0.6, 0.0, -1.9, 0.0])
    moved = forward_points(variant, q)["tool"] - forward_points(default_robot(), q)["tool"]
    assert np.linalg.norm(moved) > 1e-3


def test_bad_parameter_file_names_the_field(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text((default_robot_text := open(
        __import__("cornerlab.models.robot_params", fromlist=["MODELS_DIR"]).MODELS_DIR
        / "irb1600.yaml").read()).replace("gear_ratio: 150.0", "gear_ratio: -1.0"))
    with pytest.raises(ValueError, match="joint 2 .*gear_ratio must be > 0"):
        load_robot(bad)
    assert "gear_ratio: -1.0" in bad.read_text() and default_robot_text
    with pytest.raises(FileNotFoundError, match="no robot parameter file"):
        load_robot(tmp_path / "missing.yaml")
