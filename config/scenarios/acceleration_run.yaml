# Standstill -> 4500 rpm under high traction torque, cruise, coast down; healthy bearings and gears.
# Order lines fan out in a spectrogram; an order-tracking monitor must stay quiet all the way.
name: acceleration_run
description: standstill to 4500 rpm under high traction torque, cruise, coast down; healthy
duration_s: 180
seed: 1
initial:
  speed_rpm: 0
  torque_nm: 0
events:
  - {at_s: 2,   set: {torque_nm: 4500}, label: traction on}
  - {at_s: 2,   ramp: {speed_rpm: 4500}, over_s: 75, label: accelerate}
  - {at_s: 77,  set: {torque_nm: 1500}, label: cruise}
  - {at_s: 120, set: {torque_nm: 0}, label: coast}
  - {at_s: 120, ramp: {speed_rpm: 1000}, over_s: 60, label: coast down}
