robot: ABB IRB 1600-6/1.2
robot_model: irb1600
period: 0.004032
experiment: sine
controller: abb
num_joints: 6
gains:
  ki: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  kp: [20.0, 20.0, 20.0, 20.0, 20.0, 20.0]
  kv: [1.8, 1.4, 0.3, 0.1, 0.14, 0.1]
gain_units: 'Table 2.1 units: kp 1/s; kv, ki act on motor-side velocity error (joint-side
  gain = gear_ratio * value), see systems/axis_computer.py'
tool_offset: [0.0, 0.0, 0.05]
camera_period: 0.004032
camera_latency: 0.0
complete: true
stop_reason: ''
notes: 'lab twin: nominal robot + hidden effects + sensor noise'
extra:
  lab_twin: 'true'
  seed: '2026'
