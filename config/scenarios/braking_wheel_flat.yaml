# Hard braking from cruise, a flat appears on the left wheel, then the train accelerates again.
name: braking_wheel_flat
description: hard braking, then a wheel flat appears and the train accelerates again
duration_s: 120
seed: 21
initial:
  speed_rpm: 3200
  torque_nm: 1500
events:
  - {at_s: 10, set: {torque_nm: 0}, label: traction off}
  - {at_s: 10, ramp: {speed_rpm: 300}, over_s: 12, label: hard braking}
  - {at_s: 22, set: {fault.wheel_left.flat_length_mm: 50}, label: wheel flat after the skid}
  - {at_s: 30, set: {torque_nm: 4000}, label: traction on}
  - {at_s: 30, ramp: {speed_rpm: 3000}, over_s: 45, label: accelerate again}
  - {at_s: 75, set: {torque_nm: 1500}, label: cruise}
