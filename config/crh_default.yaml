# loco_vib default machine: the CRH-series locomotive transmission of Yang et al., "Vibration analysis
# of locomotive transmission system", Eng. Res. Express 2 (2020) 035001 (the "paper").
# SI units throughout. Every value says where it comes from: "paper §4" or "assumed: why".
# Axes: x along the shafts (axial), y horizontal across them, z vertical up.
# Values marked "calibrated" were fitted (within the physical range given) so that
# `loco-vib modal --speed 374` reproduces the paper's Table 1; see README "Calibration".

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
    segments:                           # assumed: pinion shaft 0.45 m long between coupling and outer bearing
      - {length: 0.45, outer_diameter: 0.075, inner_diameter: 0.0, elements: 9}   # assumed: journal ≈ pinion root circle (74 mm)
    components:
      - type: disk                      # coupling half on the pinion shaft end
        name: coupling_hub
        position: 0.0
        mass: 40.0                      # assumed: gear-type coupling hub and sleeve
        polar_inertia: 0.3              # assumed: hub ≈ 40 kg at r ≈ 0.12 m
        diametral_inertia: 0.2
      - type: torsional_inertia         # the traction motor rotor, carried by its own bearings: torque only
        name: motor_rotor
        position: 0.0
        polar_inertia: 8.0              # assumed: 300–400 kW traction motor rotor (typ. 5–10 kg·m²)
      - type: bearing
        name: gearbox_bearing_motor_side
        position: 0.15
        rollers: 18                     # assumed: tapered roller pair of a 65–75 mm pinion journal
        roller_diameter: 0.016
        pitch_diameter: 0.105
        contact_angle_deg: 15.0
        rows: 2
        row_spacing: 0.04
        clearance: 0.0                  # assumed: adjusted to zero end play
        contact_stiffness: 1.5e9        # assumed: Palmgren line contact, 25 mm rollers, N/m^(10/9)
        contact_damping: 2.0e3          # assumed: ~1 % of critical on the contact
      - type: gear
        name: pinion
        position: 0.30
        teeth: 14                       # paper §4: z1 = 14
        module: 0.006                   # paper §4: m = 6 mm (normal module)
        face_width: 0.10                # assumed: typical 80–120 mm for this module
        helix_angle_deg: 20.0           # assumed: CRH gearboxes use helical gears, 15–25°
        pressure_angle_deg: 20.0        # assumed: standard normal pressure angle
        eccentricity: 5.0e-6            # assumed: ISO quality 6 run-out
      - type: bearing
        name: gearbox_bearing_gear_side
        position: 0.42
        rollers: 18
        roller_diameter: 0.016
        pitch_diameter: 0.105
        contact_angle_deg: 15.0
        rows: 2
        row_spacing: 0.04
        clearance: 0.0
        contact_stiffness: 1.5e9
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
        contact_stiffness: 2.6e9        # assumed: Palmgren line contact, 50 mm rollers, inner+outer in series
        contact_damping: 5.0e3          # assumed
        housing_mass: 135.0             # calibrated: axle box 60–150 kg; √(mean vertical k of both boxes / m_b) = 7717 rad/s (paper §4.2)
        housing_inertia: 2.0            # assumed: cast axle box
        support_stiffness: [5.0e6, 1.5e7, 1.0e6]    # assumed: primary suspension (lateral, longitudinal, vertical) per box
        support_damping: [1.0e4, 1.0e4, 2.0e4]      # assumed: primary damper ~20 kN·s/m vertical
        support_rotational_stiffness: 2.0e6         # assumed: primary spring pair ±0.35 m about the axle (≈1.5e7 N/m · 0.35² m²)
      - type: wheel
        name: wheel_left
        position: 0.30                  # rolling circles 1.5 m apart (standard gauge)
        mass: 305.0                     # paper §4: wheel mass 305 kg
        polar_inertia: 18.75            # paper §4: lumped inertia I_o1 = 18.75 kg·m² (taken as the wheel's)
        diametral_inertia: 9.4          # assumed: ≈ I_o1/2 (thin disc)
        radius: 0.46                    # assumed: CRH wheel 920 mm new
      - type: gear
        name: big_gear
        position: 0.62                  # assumed: gear inboard of the left wheel
        teeth: 63                       # paper §4: z2 = 63
        module: 0.006
        face_width: 0.10
        helix_angle_deg: 20.0
        pressure_angle_deg: 20.0
        mass: 110.0                     # calibrated: gear wheel 80–150 kg
        polar_inertia: 3.2              # calibrated: consistent with mass and the 0.4 m pitch circle
        diametral_inertia: 1.7
        eccentricity: 1.0e-5            # assumed
      - type: wheel
        name: wheel_right
        position: 1.80
        mass: 305.0
        polar_inertia: 18.75
        diametral_inertia: 9.4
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
        contact_stiffness: 2.6e9
        contact_damping: 5.0e3
        housing_mass: 135.0
        housing_inertia: 2.0
        support_stiffness: [5.0e6, 1.5e7, 1.0e6]
        support_damping: [1.0e4, 1.0e4, 2.0e4]
        support_rotational_stiffness: 2.0e6

meshes:
  - name: gear_mesh
    pinion: pinion
    gear: big_gear
    mean_stiffness: 2.0e9               # ISO 6336: c_γ ≈ 20 N/(mm·µm) × 100 mm face width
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
