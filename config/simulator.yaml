# Defaults of the loco_vib_simulator node in the ROS 2 params-file format.
# Use: simulator --ros-args --params-file config/simulator.yaml   (or loco-vib sim --ros-args --params-file ...)
# "/**/loco_vib_simulator" matches the node in any namespace (e.g. -r __ns:=/axle1).
# Units are in the parameter names or in `loco-vib param describe /loco_vib_simulator NAME`.
# The read-only `config` parameter (model file) defaults to the package's config/crh_default.yaml.
/**/loco_vib_simulator:
  ros__parameters:
    real_time_factor: 1.0
    sample_rate_hz: 20000.0   # Hz
    block_size: 1000   # samples
    seed: 0
    publish_clock: false
    reliable_streams: false
    scenario: ''   # scenario file (YAML) to play from the first block, e.g. config/scenarios/acceleration_run.yaml
    scenario_loop: false
    speed_rpm: 3200.0   # rpm
    speed_ramp_rpm_per_s: 500.0   # rpm/s
    torque_nm: 2000.0   # N*m
    excitation:
      random_force_n: 500.0
      track_irregularity: none
      mesh_stiffness_variation: true
    fault:
      bearing_left:
        outer_race_depth_mm: 0.0
        inner_race_depth_mm: 0.0
        roller_depth_mm: 0.0
        defect_width_mm: 4.0
      bearing_right:
        outer_race_depth_mm: 0.0
        inner_race_depth_mm: 0.0
        roller_depth_mm: 0.0
        defect_width_mm: 4.0
      gear:
        tooth_crack_loss: 0.0
      wheel_left:
        flat_length_mm: 0.0
        polygon_amplitude_mm: 0.0
        polygon_order: 20
      wheel_right:
        flat_length_mm: 0.0
        polygon_amplitude_mm: 0.0
        polygon_order: 20
    sensor:   # sensor and data faults (nominal values = no fault)
      bearing_left:
        dropout: false
        stuck: false
        spike_rate_hz: 0.0   # Hz
        spike_amplitude_m_s2: 500.0   # m/s^2
        gain: 1.0
        bias_m_s2: 0.0   # m/s^2
        extra_noise_m_s2: 0.0   # m/s^2
        block_loss_probability: 0.0
        time_offset_ms: 0.0   # ms
        sign_flip: false
      bearing_right:
        dropout: false
        stuck: false
        spike_rate_hz: 0.0   # Hz
        spike_amplitude_m_s2: 500.0   # m/s^2
        gain: 1.0
        bias_m_s2: 0.0   # m/s^2
        extra_noise_m_s2: 0.0   # m/s^2
        block_loss_probability: 0.0
        time_offset_ms: 0.0   # ms
        sign_flip: false
      wheel_left:
        dropout: false
        stuck: false
        spike_rate_hz: 0.0   # Hz
        spike_amplitude_m_s2: 500.0   # m/s^2
        gain: 1.0
        bias_m_s2: 0.0   # m/s^2
        extra_noise_m_s2: 0.0   # m/s^2
        block_loss_probability: 0.0
        time_offset_ms: 0.0   # ms
        sign_flip: false
      wheel_right:
        dropout: false
        stuck: false
        spike_rate_hz: 0.0   # Hz
        spike_amplitude_m_s2: 500.0   # m/s^2
        gain: 1.0
        bias_m_s2: 0.0   # m/s^2
        extra_noise_m_s2: 0.0   # m/s^2
        block_loss_probability: 0.0
        time_offset_ms: 0.0   # ms
        sign_flip: false
