# KUKA KR300 R2500 ultra SE with a 200 kg payload: the robot of the real measured runs
# (../shared/datasets/kuka_kr300/, source JonasWeigand/Robot_Identification, MIT licence).
# Schema: cornerlab/models/robot_params.py (SI units; every link quantity in its DH frame).
# Built from the dataset's parameters.yaml (the source's Robotics Toolbox model
# model_KUKA_Quantec_Ultra_KR300.m) by the rules below; tests/test_kuka_kr300.py repeats
# the conversion from parameters.yaml and checks this file against it.
#
# Kinematics: standard DH (Corke's Link, the same convention as thesis eq 3.1).
#  * q is the KUKA axis angle in the source's "global" coordinates: the source evaluates its
#    model at q_rel + qs, qs = [0, -90, 90, 0, 0, 0] deg (KUKA's home pose, where every
#    recorded run starts: the recordings are relative to it). The importer
#    (importers/kuka_kr300.py) adds qs, so q here = q_rel + qs and theta_offset is the DH
#    table's own offset (pi/2 on joint 3). position_limits: the table's qlim.
#  * base_rpy: the source's base transform, trotx(180 deg): DH frame 0 has z down.
#    The tool transform troty(-90 deg) only turns the tool frame; no tool point is tracked.
#  * sign +1 on every joint, checked against the data (tests/test_kuka_kr300.py and the
#    README section): the model's gravity torques on axes 2, 3, 5 at the start pose and
#    along the runs have the sign of the measured torques, and on axes 1-3 the gear
#    deflection (motor minus link encoder) has the sign of the measured torque.
# Links: mass, com, inertia as published. The source's inertia order [Lxx, Lyy, Lzz, Lxy,
#  Lyz, Lxz] is reordered to ours [Ixx, Iyy, Izz, Ixy, Ixz, Iyz] (tensor entries, as the
#  Toolbox and Drake's RotationalInertia both use).
#  * Link 6 (flange 17.78 kg at z = -0.050 m + payload 200 kg at z = +0.100 m, lumped, com as
#    published) has no inertia tensor in the source. Estimate: the payload a solid steel-like
#    cylinder r = 0.20 m, h = 0.20 m (density 7960 kg/m^3, its centre 0.100 m out as
#    published), the flange a disc r = 0.15 m, h = 0.10 m; parallel-axis theorem about the
#    lumped com: Ixx = Iyy = 3.149, Izz = 4.200 kg m^2. Uncertain by a factor ~2 (the
#    payload's shape is not published); it enters axes 4-6 only.
# Drives: gear ratios are the source's exact fractions (para.u: 1798/7, 1872/7, 757/3, 221,
#  5032/21, 206793/1340), rotor inertias its Jm (para.J_mr says 0.01 for axes 4-6: one
#  opinion, see README). torque_limit: para.torque_amp_limit = 50 N m (motor) times N.
#  velocity_limit: the data sheet's axis speeds (105, 101, 107, 114, 113, 175 deg/s, approx.).
# Friction (the robot's truth for a replay): the Toolbox's actuator figures referred to the
#  joint: Coulomb |Tc| N, viscous B N^2 (the source divides by N and N^2), symmetric, no
#  Stribeck bump. The hydraulic weight counterbalance of axis 2 is NOT in the nominal model
#  (parameters.yaml does not list it; the source adds a gas-spring model): the diagnosis is
#  expected to see it as a static torque on joint 2.
name: KUKA KR300 R2500 ultra SE (200 kg payload)
base_mass: 200.0
base_xyz: [0.0, 0.0, 0.0]
base_rpy: [3.141592653589793, 0.0, 0.0]
gravity: 9.81
wrist_center_frame: 4
joints:
  - {name: joint_1, d: -0.675, a: 0.350, alpha: 1.5707963267948966, theta_offset: 0.0,
     position_limits: [-2.5656340004316642, 2.5656340004316642], velocity_limit: 1.8326,
     torque_limit: 12842.857142857143, gear_ratio: 256.85714285714283, rotor_inertia: 0.00923}
  - {name: joint_2, d: -0.189, a: 1.15, alpha: 0.0, theta_offset: 0.0,
     position_limits: [-2.443460952792061, -0.08726646259971647], velocity_limit: 1.7628,
     torque_limit: 13371.428571428571, gear_ratio: 267.42857142857144, rotor_inertia: 0.0118}
  - {name: joint_3, d: 0.189, a: 0.041, alpha: -1.5707963267948966,
     theta_offset: 1.5707963267948966,
     position_limits: [-1.9547687622336491, 2.670353755551324], velocity_limit: 1.8675,
     torque_limit: 12616.666666666666, gear_ratio: 252.33333333333334, rotor_inertia: 0.0118}
  - {name: joint_4, d: -1.0, a: 0.0, alpha: 1.5707963267948966, theta_offset: 0.0,
     position_limits: [-6.1086523819801535, 6.1086523819801535], velocity_limit: 1.9897,
     torque_limit: 11050.0, gear_ratio: 221.0, rotor_inertia: 0.00173}
  - {name: joint_5, d: 0.0, a: 0.0, alpha: -1.5707963267948966, theta_offset: 0.0,
     position_limits: [-2.1380283336930535, 2.1380283336930535], velocity_limit: 1.9722,
     torque_limit: 11980.952380952382, gear_ratio: 239.61904761904762, rotor_inertia: 0.00173}
  - {name: joint_6, d: -0.24, a: 0.0, alpha: 3.141592653589793, theta_offset: 0.0,
     position_limits: [-6.1086523819801535, 6.1086523819801535], velocity_limit: 3.0543,
     torque_limit: 7716.156716417911, gear_ratio: 154.32313432835822, rotor_inertia: 0.00173}
links:
  - {name: link_1, mass: 395.40, com: [-0.353, 0.174, -0.004],
     inertia: [16.733765, 29.799119, 32.814954, -1.703664, 4.404062, 0.129384]}
  - {name: link_2, mass: 339.12, com: [-0.709, -0.001, 0.023],
     inertia: [7.507819, 88.886691, 88.673761, 0.430046, -4.396607, 0.173157]}
  - {name: link_3, mass: 105.21, com: [-0.018, -0.018, -0.076],
     inertia: [10.783798, 10.186135, 1.943179, 0.118474, -0.101950, -0.606384]}
  - {name: link_4, mass: 35.80, com: [0.0, 0.236, 0.001],
     inertia: [0.425035, 0.217993, 0.428465, -0.000004, -0.000027, -0.011353]}
  - {name: link_5, mass: 31.46, com: [0.0, -0.080, -0.009],
     inertia: [0.283826, 0.229562, 0.258266, -0.000004, -0.000120, -0.019521]}
  - {name: link_6, mass: 217.78, com: [0.0, 0.0, 0.08775828818],
     inertia: [3.149, 3.149, 4.200, 0.0, 0.0, 0.0]}
tool:
  name: none
  mass: 0.0
  tracked_point: [0.0, 0.0, 0.0]
friction:
  # joint side: coulomb = |Tc| N, viscous = B N^2 (parameters.yaml's actuator figures).
  - {coulomb_pos: 188.0, coulomb_neg: 188.0, static_pos: 188.0, static_neg: 188.0,
     viscous_pos: 97.40, viscous_neg: 97.40, smoothing_velocity: 0.002}
  - {coulomb_pos: 490.0, coulomb_neg: 490.0, static_pos: 490.0, static_neg: 490.0,
     viscous_pos: 763.9, viscous_neg: 763.9, smoothing_velocity: 0.002}
  - {coulomb_pos: 470.0, coulomb_neg: 470.0, static_pos: 470.0, static_neg: 470.0,
     viscous_pos: 5347.6, viscous_neg: 5347.6, smoothing_velocity: 0.002}
  - {coulomb_pos: 99.0, coulomb_neg: 99.0, static_pos: 99.0, static_neg: 99.0,
     viscous_pos: 93.58, viscous_neg: 93.58, smoothing_velocity: 0.002}
  - {coulomb_pos: 99.0, coulomb_neg: 99.0, static_pos: 99.0, static_neg: 99.0,
     viscous_pos: 93.58, viscous_neg: 93.58, smoothing_velocity: 0.002}
  - {coulomb_pos: 57.5, coulomb_neg: 57.5, static_pos: 57.5, static_neg: 57.5,
     viscous_pos: 52.52, viscous_neg: 52.52, smoothing_velocity: 0.002}
notes: >-
  Nominal KUKA KR300 R2500 ultra SE with 200 kg payload from the dataset's parameters.yaml
  (source JonasWeigand/Robot_Identification, MIT): DH, masses, centres of mass, inertias,
  rotor inertias, gear ratios and actuator friction as published; link 6's inertia
  estimated (payload as a cylinder); no hydraulic counterbalance.
