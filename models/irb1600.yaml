# ABB IRB 1600-6/1.2 with the 3-D printed LED tracking tool (thesis chapter 2).
# Schema: cornerlab/models/robot_params.py (SI units; every link quantity in its DH frame).
#
# Kinematics: DH table 3.1 (standard DH, theta_i = q_i + theta_offset_i), so
#   theta_2 = q_2 - pi/2 and theta_5 = q_5 + pi, all joint signs +1.
# Limits: Table 2.2 (positions and velocities, rad and rad/s).
#
# Links 1-3: mass and centre of mass from Table 4.2 and eqs 4.34-4.39, inertia from
# eqs 4.40-4.42. How the thesis figures were resolved (tests/test_model_params.py
# repeats the conversion from the printed numbers):
#  * Table 4.2 gives r_{i-1,ci}, the vector from the origin of frame i-1 to the centre
#    of mass, in frame i (Spong's Newton-Euler notation of sec 3.2; r_{0,1} = [a1,-d1,0]
#    of eq 4.37 confirms the frame). Stored here: r_{i-1,ci} - r_{i-1,i}, the centre of
#    mass from the link's own origin (link 3: r_{2,c3} itself, DH frame 3 sits at the elbow).
#  * The inertia matrices are not in one unit. Read as kg*mm^2, I_1 = 1.08 kg m^2 for the
#    104 kg link 1 (radius of gyration 0.10 m) and I_3 = 0.25..0.39 kg m^2 for the 51 kg
#    link 3 (0.08 m) are plausible, but I_2 would be 689 kg m^2 for a 20 kg, 0.475 m
#    link (radius of gyration 5.8 m: impossible). Read as g*mm^2, I_2 = 0.69 kg m^2
#    (0.18 m, close to a 0.475 m rod's 0.14 m) is plausible and I_1, I_3 would be
#    1000x too small. So I_1 and I_3 are kg*mm^2 (x1e-6) and I_2 is g*mm^2 (x1e-9).
#  * Link 3 of the 3-DOF model (fig 4.25) has its x axis along the forearm towards
#    the wrist centre (r_{2,3} = [a3, 0, 0], a3 = d4 = 0.6) and z along the joint axis.
#    In DH frame 3 of the 6-DOF table that axis is z3 (x' = z3, y' = -x3, z' = -y3),
#    so com and inertia are rotated: com_DH = [-y', -z', x'], I_DH = diag(Iyy', Izz', Ixx').
#  * Thesis' products of inertia are used as printed (tensor convention).
# Estimates for what the thesis lacks (documented in README, "Model assumptions"):
#  * Links 4-6 are light (the thesis' 51 kg link 3 is the whole forearm with the wrist
#    motors); the data sheet's 250 kg total minus links 1-3 (175 kg) leaves ~73 kg for
#    the welded base.
#  * Gear ratios and rotor inertias: typical of 6 kg-class robots' RV/harmonic drives
#    and small AC servo motors; reflected inertia N^2*J_m is of the order of the link
#    inertia on axes 1-3, as on real arms.
#  * Torque limits (joint side) cover twice the worst static gravity torque.
name: ABB IRB 1600-6/1.2
base_mass: 73.0
gravity: 9.81
wrist_center_frame: 4
joints:
  - {name: joint_1, d: 0.4865, a: 0.15, alpha: -1.5707963267948966, theta_offset: 0.0,
     position_limits: [-1.9199, 1.9199], velocity_limit: 2.6180, torque_limit: 300.0,
     gear_ratio: 120.0, rotor_inertia: 2.0e-4}
  - {name: joint_2, d: 0.0, a: 0.475, alpha: 0.0, theta_offset: -1.5707963267948966,
     position_limits: [-1.0996, 2.3736], velocity_limit: 2.7925, torque_limit: 700.0,
     gear_ratio: 150.0, rotor_inertia: 2.0e-4}
  - {name: joint_3, d: 0.0, a: 0.0, alpha: -1.5707963267948966, theta_offset: 0.0,
     position_limits: [-4.1015, 0.9599], velocity_limit: 2.9671, torque_limit: 300.0,
     gear_ratio: 120.0, rotor_inertia: 1.0e-4}
  - {name: joint_4, d: 0.600, a: 0.0, alpha: 1.5707963267948966, theta_offset: 0.0,
     position_limits: [-3.4907, 3.4907], velocity_limit: 5.5851, torque_limit: 60.0,
     gear_ratio: 80.0, rotor_inertia: 3.0e-5}
  - {name: joint_5, d: 0.0, a: 0.0, alpha: 1.5707963267948966, theta_offset: 3.141592653589793,
     position_limits: [-2.0071, 2.0071], velocity_limit: 6.9813, torque_limit: 60.0,
     gear_ratio: 80.0, rotor_inertia: 3.0e-5}
  - {name: joint_6, d: 0.065, a: 0.0, alpha: 0.0, theta_offset: 0.0,
     position_limits: [-6.9813, 6.9813], velocity_limit: 8.0285, torque_limit: 30.0,
     gear_ratio: 50.0, rotor_inertia: 2.0e-5}
links:
  # Table 4.2: r_{0,c1} = [0.052, -0.3433, -0.0119] minus r_{0,1} = [0.15, -0.4865, 0].
  - name: link_1
    mass: 104.3934
    com: [-0.098, 0.1432, -0.0119]
    inertia: [1.0778159, 1.0108237, 0.2254076, 0.0019394, 0.0242070, -0.0131317]
  # r_{1,c2} = [0.2019, -0.0002, -0.1828] minus r_{1,2} = [0.475, 0, 0].
  - name: link_2
    mass: 20.4525
    com: [-0.2731, -0.0002, -0.1828]
    inertia: [0.6887750265, 0.0529500609, 0.7030240814, -0.0021534178, -0.0000839612,
              -0.0485985516]
  # r_{2,c3} = [0.0968, 0.0111, 0.0153] in the 3-DOF frame, rotated to DH frame 3.
  - name: link_3
    mass: 50.5887
    com: [-0.0111, -0.0153, 0.0968]
    inertia: [0.3059867, 0.3883915, 0.2494446, 0.0, 0.0, 0.0]
  # Estimates: the forearm tube ahead of the wrist motors (frame 4 sits at the wrist
  # centre, the forearm axis is +y4), the wrist housing, the flange.
  - {name: link_4, mass: 1.0, com: [0.0, -0.08, 0.0], inertia: [4.0e-3, 5.0e-4, 4.0e-3, 0, 0, 0]}
  - {name: link_5, mass: 0.8, com: [0.0, 0.0, 0.0], inertia: [8.0e-4, 8.0e-4, 8.0e-4, 0, 0, 0]}
  - {name: link_6, mass: 0.2, com: [0.0, 0.0, -0.005], inertia: [1.0e-4, 1.0e-4, 1.5e-4, 0, 0, 0]}
tool:
  # The 3-D printed PLA tracker of fig 2.1 (~0.2 kg) with three LEDs (fig 2.9): one LED
  # at a different level, large spread. Tracked point: the tool's cylinder axis 50 mm
  # out from the flange.
  name: led_tracker
  mass: 0.25
  com: [0.0, 0.0, 0.03]
  inertia: [1.5e-4, 1.5e-4, 1.0e-4, 0, 0, 0]
  tracked_point: [0.0, 0.0, 0.05]
  leds:
    - [0.04, 0.0, 0.04]
    - [-0.02, 0.035, 0.04]
    - [-0.02, -0.035, 0.07]
# Joint friction (the robot's truth; controllers never read it, they use an identified
# map, models/friction_map_*.yaml). Schema: JointFriction in robot_params.py, joint side,
# N m and rad/s; levels are magnitudes, "_pos"/"_neg" the two directions (real gears are
# not symmetric, figs 4.1-4.3 show different branches).
# What the magnitudes rest on (the thesis prints no friction numbers, its maps are plots):
#  * Calibrated to the thesis' own PD validation (sec 4.1.2, Ki = 0, 0.5 rad/s), whose
#    error bands without feedforward were 7.2, 6.0 and 14e-4 rad on joints 1-3: with
#    cornerlab's reading of Table 2.1 (systems/axis_computer.py, Kv' = N kv) these levels
#    give this twin's simulated PD bands of the same size (diagrams/friction_experiments).
#    At a reversal friction jumps by Fs+ + Fs-; the static estimate (Fs+ + Fs-) / (N kv Kp)
#    is ~0.55x the simulated band, the rest is the overshoot of the lightly damped loops.
#    Joint 3's low Kv (Table 2.1) is why the thesis saw its largest friction effect there.
#  * So the twin's friction explains the thesis' whole PD band (the real robot has other
#    errors too). It is low for real hardware: published ABB data for the larger IRB 2400
#    (reference-global.com, doi 10.2478/ama-2025-0064) has Fc 17-31 N m on axes 1-3, and a
#    small AC servo's own losses through 120:1 are several N m. Friction that large would,
#    with the gains read as here, give errors 10-20x the thesis' bands: the thesis' data
#    bound the friction this twin's loops may see (or the gain reading is too soft).
#  * Shape: Stribeck bump Fs ~ 1.3 Fc with vs 0.08-0.15 rad/s, inside Table 4.1's
#    0.05-0.9 rad/s so the identification sees it; viscous so that friction roughly
#    doubles between 0.3 and 0.9 rad/s, as gear oil does; + about 15 % above -.
#  * Wrist joints 4-6: a fifth to a tenth of axes 1-2 (smaller motors and gears), not
#    identified (thesis sec 4.1: coupled wrist gearing).
#  * smoothing_velocity: the width of the smooth zero crossing, standing in for stiction
#    (real joints reverse within microradians). 1 mrad/s on axes 1-3, 50x below Table
#    4.1's lowest speed; 5 mrad/s on the light wrist axes. Bounded below by the 1 ms plant
#    step: the friction force is applied explicitly, so h * (Fs / v_eps) / M < 1 is kept
#    on every joint (<= 0.35 on axes 1-3 even with only the reflected rotor inertia).
#    A wider crossing makes slow reversals (0.1 rad/s sines) take 0.5 s, which the
#    thesis' step-switching compensator cannot follow.
friction:
  - {coulomb_pos: 0.75, coulomb_neg: 0.64, static_pos: 0.98, static_neg: 0.84,
     stribeck_velocity_pos: 0.15, stribeck_velocity_neg: 0.12,
     viscous_pos: 0.92, viscous_neg: 0.81, smoothing_velocity: 0.001}
  - {coulomb_pos: 0.57, coulomb_neg: 0.47, static_pos: 0.75, static_neg: 0.62,
     stribeck_velocity_pos: 0.10, stribeck_velocity_neg: 0.12,
     viscous_pos: 1.04, viscous_neg: 0.88, smoothing_velocity: 0.001}
  - {coulomb_pos: 0.25, coulomb_neg: 0.21, static_pos: 0.33, static_neg: 0.275,
     stribeck_velocity_pos: 0.08, stribeck_velocity_neg: 0.10,
     viscous_pos: 0.44, viscous_neg: 0.385, smoothing_velocity: 0.001}
  - {coulomb_pos: 0.17, coulomb_neg: 0.14, static_pos: 0.22, static_neg: 0.19,
     stribeck_velocity_pos: 0.10, stribeck_velocity_neg: 0.10,
     viscous_pos: 0.11, viscous_neg: 0.10, smoothing_velocity: 0.005}
  - {coulomb_pos: 0.14, coulomb_neg: 0.12, static_pos: 0.18, static_neg: 0.16,
     stribeck_velocity_pos: 0.10, stribeck_velocity_neg: 0.10,
     viscous_pos: 0.08, viscous_neg: 0.07, smoothing_velocity: 0.005}
  - {coulomb_pos: 0.07, coulomb_neg: 0.055, static_pos: 0.09, static_neg: 0.07,
     stribeck_velocity_pos: 0.10, stribeck_velocity_neg: 0.10,
     viscous_pos: 0.033, viscous_neg: 0.028, smoothing_velocity: 0.005}
notes: >-
  Nominal parameters from the thesis (Tables 2.2, 3.1, 4.2; eqs 4.34-4.42) with the
  documented estimates above for base, links 4-6, tool, drives and joint friction.
