# loco-vib dataset examples/dataset_outer_race.yaml --out datasets/outer_race
# 2 speeds x 3 outer-race depths x 2 seeds = 12 runs of 2 s, each a bag plus 0.5 s windows.
base: {duration_s: 2, speed_rpm: 3200, fault_onset_s: 0.5}
sweep:
  speed_rpm: [1600, 3200]
  fault.bearing_left.outer_race_depth_mm: [0.0, 0.05, 0.1]
seeds: 2
outputs: [bag, windows]
window_s: 0.5
