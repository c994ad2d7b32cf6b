# Healthy vehicle at cruise: good track -> German high-interference track -> good track.
# A false-alarm test: no fault verdict may follow the rough section.
name: rough_track_section
description: healthy; good track, a rough (german_high) section, good track again (false-alarm test)
duration_s: 150
seed: 31
initial:
  speed_rpm: 3200
  torque_nm: 2000
  excitation.track_irregularity: none
events:
  - {at_s: 30,  set: {excitation.track_irregularity: german_low}, label: good track}
  - {at_s: 60,  set: {excitation.track_irregularity: german_high}, label: rough section}
  - {at_s: 60,  set: {excitation.random_force_n: 2000}}
  - {at_s: 110, set: {excitation.track_irregularity: german_low}, label: good track again}
  - {at_s: 110, set: {excitation.random_force_n: 500}}
