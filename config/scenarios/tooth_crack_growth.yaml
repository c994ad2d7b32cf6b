# A pinion tooth crack grows at cruise (mesh-stiffness loss of the cracked tooth 0 -> 0.6).
name: tooth_crack_growth
description: a pinion tooth crack grows at cruise (stiffness loss 0 to 0.6)
duration_s: 150
seed: 41
initial:
  speed_rpm: 2800
  torque_nm: 2500
events:
  - {at_s: 20, ramp: {fault.gear.tooth_crack_loss: 0.6}, over_s: 120, law: exponential, label: crack grows}
