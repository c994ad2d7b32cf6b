# A 22nd-order polygon grows on the left wheel (radius amplitude 0 -> 0.05 mm) at 3200 rpm cruise, then a slower
# section moves its line (N × wheel speed) down with the speed.
name: wheel_polygon_growth
description: a 22nd-order polygon grows on the left wheel tread (0 to 0.05 mm) at cruise, then a slower section
duration_s: 120
seed: 51
initial:
  speed_rpm: 3200
  torque_nm: 2000
  fault.wheel_left.polygon_order: 22
events:
  - {at_s: 20, ramp: {fault.wheel_left.polygon_amplitude_mm: 0.05}, over_s: 80, label: polygon grows}
  - {at_s: 80, ramp: {speed_rpm: 2400}, over_s: 10, label: slower section}
