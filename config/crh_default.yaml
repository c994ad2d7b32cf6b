# loco_vib default machine: the CRH-series locomotive transmission of Yang et al., "Vibration analysis
# of locomotive transmission system", Eng. Res. Express 2 (2020) 035001 (the "paper").
# SI units throughout. Every value says where it comes from: "paper §4" or "assumed: why".
# Axes: x along the shafts (axial), y horizontal across them, z vertical up.
# Values marked "calibrated to Table 1 (rad/s reading)" were fitted, each within the physical range given,
# so that the first five rotor-family modes of `loco-vib modal --speed 374` match the paper's Table 1
# (ω in rad/s: 49.99, 57.87, 85.94, 149.45, 161.70 Hz); `make calibrate` reruns the fit and checks this file
# (loco_vib/analysis/calibration.py; README "The paper").

materials:
  steel:                                # assumed: axle steel EA4T / 42CrMo4, handbook values
    youngs_modulus: 2.1e11
    shear_modulus: 8.1e10
    density: 7850

shafts:
  - name: motor_shaft                   # pinion shaft, driven by the body-hung traction motor
    material: steel
    speed_ratio: 1.0                    # it is the motor shaft: its speed is the motor speed
    y: 0.24586                          # centre distance m_n(z1+z2)/(2 cos β) = 0.006·77/(2 cos 20°), horizontal layout (assumed)
    z: 0.0
    segments:                           # pinion shaft: coupling end, motor-side bearing, pinion, gear-side bearing
      # journal diameter calibrated to Table 1 (rad/s reading), range 65–90 mm (below the pinion root circle 74 mm to its tip circle 101 mm); overhang
      # coupling → motor-side bearing calibrated to Table 1 (rad/s reading), range 0.10–0.25 m; pinion 0.15 m and the gear-side bearing 0.27 m past it
      - {length: 0.1951, outer_diameter: 0.08595, inner_diameter: 0.0, elements: 4}
      - {length: 0.15, outer_diameter: 0.08595, inner_diameter: 0.0, elements: 3}
      - {length: 0.12, outer_diameter: 0.08595, inner_diameter: 0.0, elements: 3}
      - {length: 0.03, outer_diameter: 0.08595, inner_diameter: 0.0, elements: 1}
    components:
      - type: disk                      # coupling half on the pinion shaft end
        name: coupling_hub
        position: 0.0
        mass: 59.36                      # calibrated to Table 1 (rad/s reading), range 20–80 kg (gear-type coupling hub and sleeve)
        polar_inertia: 0.2807              # calibrated to Table 1 (rad/s reading), range 0.1–0.8 kg·m²
        diametral_inertia: 0.2796          # calibrated to Table 1 (rad/s reading), range 0.05–0.5 kg·m²
      - type: torsional_inertia         # the traction motor rotor, carried by its own bearings: torque only
        name: motor_rotor
        position: 0.0
        polar_inertia: 5.234              # calibrated to Table 1 (rad/s reading), range 5–10 kg·m² (300–800 kW traction motor rotors)
      - type: bearing
        name: gearbox_bearing_motor_side
        position: 0.1951
        rollers: 18                     # assumed: tapered roller pair of a 65–75 mm pinion journal
        roller_diameter: 0.016
        pitch_diameter: 0.105
        contact_angle_deg: 15.0
        rows: 2
        row_spacing: 0.04
        clearance: 0.0                  # assumed: adjusted to zero end play
        contact_stiffness: 1.620e9        # N/m^(10/9), calibrated to Table 1 (rad/s reading), range 0.5e9–3e9 (Palmgren line contact, 16–25 mm rollers)
        contact_damping: 2.0e3          # assumed: ~1 % of critical on the contact
      - type: gear
        name: pinion
        position: 0.3451
        teeth: 14                       # paper §4: z1 = 14
        module: 0.006                   # paper §4: m = 6 mm (normal module)
        face_width: 0.10                # assumed: typical 80–120 mm for this module
        helix_angle_deg: 20.0           # assumed: CRH gearboxes use helical gears, 15–25°
        pressure_angle_deg: 20.0        # assumed: standard normal pressure angle
        eccentricity: 5.0e-6            # assumed: ISO quality 6 run-out
      - type: bearing
        name: gearbox_bearing_gear_side
        position: 0.4651
        rollers: 18
        roller_diameter: 0.016
        pitch_diameter: 0.105
        contact_angle_deg: 15.0
        rows: 2
        row_spacing: 0.04
        clearance: 0.0
        contact_stiffness: 1.620e9
        contact_damping: 2.0e3

  - name: axle                          # the wheelset axle (driven shaft), hollow
    material: steel
    speed_ratio: -0.2222222222222222    # −z1/z2 = −14/63 (turns opposite to the pinion)
    y: 0.0
    z: 0.0
    segments:                           # paper §4: L = 2100 mm, D = 200 mm, bore 65 mm
      - {length: 2.1, outer_diameter: 0.200, inner_diameter: 0.065, elements: 24}
    components:
      - type: bearing
        name: bearing_left              # left axle box: double-row tapered roller unit, NJ2232 class envelope
        position: 0.06
        rollers: 17                     # paper §4: 17 rollers (per row here)
        roller_diameter: 0.034          # assumed: 160×290 mm bearing, D_pw ≈ (160+290)/2
        pitch_diameter: 0.225           # assumed: (bore + outside diameter)/2 of NJ2232 (160/290 mm)
        contact_angle_deg: 10.0         # assumed: railway TBU units 10–15°
        rows: 2
        row_spacing: 0.09               # assumed: axle-box unit width 160 mm
        clearance: 0.0                  # assumed: mounted tapered units run with ~zero clearance
        contact_stiffness: 2.469e9        # calibrated to Table 1 (rad/s reading), range 1.5e9–4e9 (Palmgren line contact, 34 mm rollers, inner+outer in series)
        contact_damping: 5.0e3          # assumed
        housing_mass: 128.3             # calibrated: tied to √(mean vertical k of both boxes / m_b) = 7717 rad/s (paper §4.2) at every fit point, range 60–150 kg
        housing_inertia: 1.504            # calibrated to Table 1 (rad/s reading), range 1–6 kg·m² (cast axle box)
        support_stiffness: [6.097e6, 1.159e7, 1.144e6]    # primary suspension (lateral x, longitudinal y, vertical z) per box, calibrated to Table 1 (rad/s reading), range 2e6–1e7, 5e6–3e7, 0.5e6–2e6 N/m
        support_damping: [1.0e4, 1.0e4, 2.0e4]      # assumed: primary damper ~20 kN·s/m vertical
        support_rotational_stiffness: 3.150e6         # calibrated to Table 1 (rad/s reading), range 1e6–5e6 N·m/rad (spring pair ±0.3–0.4 m about the box)
      - type: wheel
        name: wheel_left
        position: 0.30                  # rolling circles 1.5 m apart (standard gauge)
        mass: 305.0                     # paper §4: wheel mass 305 kg
        polar_inertia: 18.75            # paper §4: lumped inertia I_o1 = 18.75 kg·m² (taken as the wheel's)
        diametral_inertia: 9.422          # calibrated to Table 1 (rad/s reading), range 9.4–18 kg·m² (I_o1/2 of a thin disc to a rim-heavy 305 kg, 0.46 m wheel)
        radius: 0.46                    # assumed: CRH wheel 920 mm new
      - type: gear
        name: big_gear
        position: 0.6787                  # calibrated to Table 1 (rad/s reading), range 0.50–0.75 m (inboard of the left wheel, gearbox 0.2–0.45 m wide)
        teeth: 63                       # paper §4: z2 = 63
        module: 0.006
        face_width: 0.10
        helix_angle_deg: 20.0
        pressure_angle_deg: 20.0
        mass: 92.81                     # calibrated to Table 1 (rad/s reading), range 80–150 kg (z = 63, m = 6 mm gear wheel)
        polar_inertia: 2.202              # calibrated to Table 1 (rad/s reading), range 2–5 kg·m² (mass at r = 0.15–0.2 m)
        diametral_inertia: 1.114          # calibrated to Table 1 (rad/s reading), range 1–3 kg·m²
        eccentricity: 1.0e-5            # assumed
      - type: wheel
        name: wheel_right
        position: 1.80
        mass: 305.0
        polar_inertia: 18.75
        diametral_inertia: 9.422
        radius: 0.46
      - type: bearing
        name: bearing_right
        position: 2.04
        rollers: 17
        roller_diameter: 0.034
        pitch_diameter: 0.225
        contact_angle_deg: 10.0
        rows: 2
        row_spacing: 0.09
        clearance: 0.0
        contact_stiffness: 2.469e9
        contact_damping: 5.0e3
        housing_mass: 128.3
        housing_inertia: 1.504
        support_stiffness: [6.097e6, 1.159e7, 1.144e6]
        support_damping: [1.0e4, 1.0e4, 2.0e4]
        support_rotational_stiffness: 3.150e6

meshes:
  - name: gear_mesh
    pinion: pinion
    gear: big_gear
    mean_stiffness: 2.274e9               # calibrated to Table 1 (rad/s reading), range 1.5e9–2.5e9 N/m (ISO 6336: c_γ 15–25 N/(mm·µm) × 100 mm face width)
    damping_ratio: 0.05                 # assumed: 3–10 % of critical is usual for gear meshes
    shape:
      kind: rectangular                 # pairs in contact alternate n ↔ n+1
      contact_ratio: 3.2                # assumed: helical ε_α ≈ 1.6 + ε_β ≈ 1.6
      smoothing_harmonics: 5            # assumed: with overlap ratio ε_β ≥ 1 a helical k_m(t) is smooth; 5 harmonics (Lanczos-smoothed) keep the shape, drop the unphysical sharp steps
    backlash: 0.0                       # m; assumed 0: the paper gives none (> 0 lets the teeth separate at light load)
    transmission_error: 2.0e-6          # assumed: ISO quality 6

wheel_rail:
  wheels: [wheel_left, wheel_right]
  axle_load: 1.4715e5                   # assumed: 15 t axle load (CRH EMU, ≤ 17 t)
  creep_longitudinal: 1.0e7             # assumed: Kalker f11 at this load (≈ 10 MN)
  creep_lateral: 9.0e6                  # assumed: Kalker f22
  contact_damping: 2.0e3                # assumed

damping:                                # assumed: Rayleigh 2 % at 50 Hz and 3 kHz (steel structure)
  ratio: 0.02
  f_low: 50.0
  f_high: 3000.0

excitation:
  random_force: 500.0                   # paper §4.2: F = 500·rand N
  random_force_bandwidth: 2000.0        # assumed: band-limited so the response is well posed
  track_irregularity: none
  mesh_stiffness_variation: true
  roller_slip: 0.015                    # Randall & Antoni 2011 (MSSP 25:485, §2.2): impacts of a bearing fault vary randomly by 1–2 % of their spacing; rms fraction of the roller pitch, per roller (fixed offset) and per cage (random phase), seeded

operating:
  motor_speed_rpm: 3200.0               # paper §4: n1 = 3200 r/min
  torque: 2000.0                        # assumed: part-load traction (rated ≈ 2.3 kN·m at 3200 rpm for 770 kW)
  gravity: 9.81

measurement_points:
  - {name: bearing_left, component: bearing_left}
  - {name: bearing_right, component: bearing_right}
  - {name: wheel_left, component: wheel_left}
  - {name: wheel_right, component: wheel_right}

# Measurement chain (loco_vib.sim.sensors): what the node and `loco-vib simulate` publish is the
# true acceleration seen through an axle-box IEPE accelerometer and a 24-bit DAQ channel. Values
# are data-sheet class values (10 mV/g ±500 g IEPE sensors such as PCB 352C03 / IMI 603C01; a
# NI 9234-class DAQ: AC coupling, alias-free to 0.45 fs, 24 bit). `model: ideal` publishes the
# true acceleration (model verification); a machine file without this section is ideal.
sensors:
  model: iepe
  sensitivity_tolerance: 0.05     # ±5 % (uniform, drawn once per seed and point)
  noise_density_m_s2_rthz: 5.0e-5 # 0.5 mg rms over 10 kHz
  highpass_hz: 0.5
  resonance_hz: 50000.0           # stud mount
  resonance_damping: 0.02
  antialias_fraction: 0.45
  antialias_taps: 65
  range_g: 500.0
  adc_bits: 24
  dc_offset_m_s2: 0.03
