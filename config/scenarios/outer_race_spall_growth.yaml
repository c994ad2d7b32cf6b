# Changing speeds while an outer-race spall on the left axle box grows from 0 to 0.2 mm.
name: outer_race_spall_growth
description: changing speeds while a left outer-race spall grows from 0 to 0.2 mm
duration_s: 300
seed: 11
initial:
  speed_rpm: 0
  torque_nm: 0
events:
  - {at_s: 0,   ramp: {speed_rpm: 3200}, over_s: 30, label: accelerate}
  - {at_s: 0,   set: {torque_nm: 3500}}
  - {at_s: 30,  set: {torque_nm: 1500}, label: cruise}
  - {at_s: 40,  ramp: {fault.bearing_left.outer_race_depth_mm: 0.2}, over_s: 220, law: exponential,
     label: spall grows}
  - {at_s: 110, ramp: {speed_rpm: 2400}, over_s: 20, label: slow section}
  - {at_s: 170, ramp: {speed_rpm: 3600}, over_s: 25, label: faster section}
  - {at_s: 170, set: {torque_nm: 2500}}
  - {at_s: 230, set: {torque_nm: 0}, label: coast}
  - {at_s: 260, ramp: {speed_rpm: 1500}, over_s: 40, label: brake}
