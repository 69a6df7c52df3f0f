# A GENERIC 70 m, 3,000 t conventional submarine. It is not any real boat.
#
# Hull coefficients: the NPS AUV II set (Healey & Lienard 1993, IEEE JOE 18(3):327-339, as in
# Fossen's MSS npsauv.m), scaled consistently with
# the mass (docs/vessel.md): every prime is
# multiplied by m'_target / m'_NPS, so that the hydrodynamic terms keep NPS's ratios to the mass.
# Mass properties and propeller: Joubert BB2 full-scale data (U. Iowa model, docs/vessel.md).
# Tanks and air system: PLACEHOLDERS sized by hand for a boat of this class
# (docs/vessel.md, "Tanks and air"); no real boat's values.
#
# Body axes: origin at the centre of buoyancy, x forward, y starboard, z down.
name: generic_70m
description: >-
  Generic 70 m, 3,000 t conventional submarine (NPS AUV II coefficients scaled to its mass,
  BB2 mass distribution and propeller, placeholder tanks). Not any real boat.

hull:
  length_m: 70.0                     # docs/vessel.md: a 70 m boat
  mass_kg: 3.0e6                     # docs/vessel.md: ~3,000 t submerged, tanks flooded (m_0)
  centre_of_gravity_m: [0.0, 0.0, 0.4]   # docs/vessel.md: BG = 0.4 m, trimmed (G below B)
  centre_of_buoyancy_m: [0.0, 0.0, 0.0]  # origin at the centre of buoyancy
  radii_of_gyration_m: [3.43, 17.5, 17.5]  # BB2 (docs/vessel.md): k_x = 0.049 L, k_y = k_z = 0.25 L
  diameter_m: 7.8                    # docs/vessel.md: the Collins class's beam (77 m, 3,353 t submerged)
  # displacement_m3 defaults to mass_kg / sea density: neutrally buoyant with tanks flooded

hydrodynamics:
  # m'_target = 3.0e6 / (0.5 * 1025 * 70^3) = 0.01707; m'_NPS = 0.0713 (docs/vessel.md).
  # 0.01707 / 0.0713 = 0.2394: every coefficient below and the resistance are multiplied by it.
  coefficient_scale: 0.2394
  coefficients:                      # NPS AUV II primes, docs/vessel.md ("db" = both bow planes:
                                     # twice NPS's per-plane "db/2" value)
    X_pp: 7.0e-3
    X_qq: -1.5e-2
    X_rr: 4.0e-3
    X_pr: 7.5e-4
    X_udot: -7.6e-3
    X_wq: -2.0e-1
    X_vp: -3.0e-3
    X_vr: 2.0e-2
    X_qds: 2.5e-2
    X_qdb: -2.6e-3                   # 2 x (-1.3e-3)
    X_rdr: -1.0e-3
    X_vv: 5.3e-2
    X_ww: 1.7e-1
    X_vdr: 1.7e-3
    X_wds: 4.6e-2
    X_wdb: 1.0e-2                    # 2 x 0.5e-2
    X_dsds: -1.0e-2
    X_drdr: -1.0e-2
    Y_pdot: 1.2e-4
    Y_rdot: 1.2e-3
    Y_pq: 4.0e-3
    Y_qr: -6.5e-3
    Y_vdot: -5.5e-2
    Y_p: 3.0e-3
    Y_r: 3.0e-2
    Y_vq: 2.4e-2
    Y_wp: 2.3e-1
    Y_wr: -1.9e-2
    Y_v: -1.0e-1
    Y_vw: 6.8e-2
    Y_dr: 2.7e-2
    Z_qdot: -6.8e-3
    Z_pp: 1.3e-4
    Z_pr: 6.7e-3
    Z_rr: -7.4e-3
    Z_wdot: -2.4e-1
    Z_q: -1.4e-1
    Z_vp: -4.8e-2
    Z_vr: 4.5e-2
    Z_w: -3.0e-1
    Z_vv: -6.8e-2
    Z_ds: -7.3e-2
    Z_db: -2.6e-2                    # 2 x (-1.3e-2)
    K_rdot: -3.4e-5
    K_pq: -6.9e-5
    K_qr: 1.7e-2
    K_vdot: 1.2e-4
    K_p: -1.1e-2
    K_r: -8.4e-4
    K_vq: -5.1e-3
    K_wp: -1.3e-4
    K_wr: 1.4e-2
    K_v: 3.1e-3
    M_qdot: -1.7e-2
    M_pp: 5.3e-5
    M_pr: 5.0e-3
    M_rr: 2.9e-3
    M_wdot: -6.8e-3
    M_q: -6.8e-2                     # NPS "Muq"
    M_vp: 1.2e-3
    M_vr: 1.7e-2
    M_w: 1.0e-1                      # NPS "Muw"
    M_vv: -2.6e-2
    M_ds: -4.1e-2
    M_db: 7.0e-3                     # 2 x 3.5e-3
    N_pdot: -3.4e-5
    N_rdot: -3.4e-3
    N_pq: -2.1e-2
    N_qr: 2.7e-3
    N_vdot: 1.2e-3
    N_p: -8.4e-4
    N_r: -1.6e-2
    N_vq: -1.0e-2
    N_wp: -1.7e-2
    N_wr: 7.4e-3
    N_v: -7.4e-3
    N_vw: -2.7e-2
    N_dr: -1.3e-2
  scaled_coefficients:               # given after scaling (not multiplied by coefficient_scale)
    # Roll added inertia 0.25 I_xx (docs/vessel.md: a free roll period near 12 s):
    # -0.25 * 3.0e6 * 3.43^2 / (0.5 * 1025 * 70^5) = -1.024e-5.
    K_pdot: -1.024e-5
    # NPS's K'vw = -0.19 is restoring in a rise; docs/vessel.md: K'vw = 0 after scaling for
    # the default boat (scenarios/roll_instability.yaml gives a sail-like positive value).
    K_vw: 0.0
  resistance_coefficient: 0.00385    # NPS C_d0 (docs/vessel.md); scaled: ~61 kN at 10 kn (docs/vessel.md)
  crossflow:                         # NPS: C_Dy 0.5, C_Dz 0.6 over 10 strips of mean section L/10
    drag_coefficient_y: 0.5          # (0.53 m at L = 5.3 m, docs/vessel.md): 7 m here
    drag_coefficient_z: 0.6
    height_m: 7.0
    breadth_m: 7.0
    strips: 10

propeller:
  # BB2 full-scale open-water polynomials (docs/vessel.md, U. Iowa model), D = 5 m.
  # At 150 rpm it absorbs roughly 8-18 MW between 10 and 2 m/s: several times a 3,000 t
  # diesel-electric boat's motor (docs/vessel.md). Its torque (~1.17 MN m at 2 m/s) against
  # W BG is what heels the boat in the standard rise.
  diameter_m: 5.0
  kt: [0.4786, -0.3652, -0.0923]
  kq: [0.063982, -0.032470, -0.021064]
  thrust_deduction: 0.1              # an assumption (docs/vessel.md)
  wake_fraction: 0.0                 # BB2 model takes J on ship speed (docs/vessel.md)
  # The paper compensates the roll by blowing more from the starboard tanks, so its boat heeled
  # starboard down: a left-handed screw (K = +Q) does that (docs/vessel.md).
  handedness: left

actuator_limits:
  # Planes and rudder: the steering-gear rule of SOLAS II-1, Reg. 29.3.2 (35 deg one side to
  # 30 deg the other in 28 s), which GL's Rules for Underwater Technology (Part 5, sec. 10)
  # apply to horizontal rudders too: 35 deg of travel, 65/28 = 2.32 deg/s. A minimum: real
  # gear is at least this fast (docs/vessel.md, "Actuator limits").
  plane_travel_deg: 35.0
  plane_rate_deg_s: 2.32
  rudder_travel_deg: 35.0
  rudder_rate_deg_s: 2.32
  # PLACEHOLDERS (docs/vessel.md): the paper's 150 rpm as the top speed, reached from rest in 30 s.
  propeller_rpm: 150.0
  propeller_rate_rpm_s: 5.0

# Six main ballast tanks, 300 m^3 in all, 5 m high (docs/vessel.md "Tanks and air",
# PLACEHOLDERS): centroids +-21-29 m from the centre of buoyancy, +-2 m off the centreline;
# tanks 2/4 port and 3/5 starboard as in the paper. Bottles 2.5 m^3 (tanks 2-5) and 2.0 m^3
# (tanks 1, 6) at 250 bar and 288 K; blow throat 1.5e-3 m^2 (44 mm); flood port 0.8 m^2,
# C_h 0.7, loss 1.5; vent 0.05 m^2, discharge coefficient 0.6; initial air pocket 1 %.
# The minimum air volume (0.1 m^3) is subopt's choice (docs/model.md).
tanks:
  - name: MBT1                     # forward centreline
    centroid_m: [29.0, 0.0, 0.0]
    volume_m3: 40.0
    height_m: 5.0
    initial_air_volume_m3: 0.40
    minimum_air_volume_m3: 0.1
    flood_port: {area_m2: 0.8, effective_area_coefficient: 0.7, loss_coefficient: 1.5}
    vent: {area_m2: 0.05, discharges_to: sea, discharge: {model: isentropic, coefficient: 0.6}}
    bottle: {volume_m3: 2.0, pressure_bar: 250.0, temperature_K: 288.0}
    blow_valve: {throat_area_m2: 1.5e-3}
  - name: MBT2                     # forward port
    centroid_m: [22.0, -2.0, 0.0]
    volume_m3: 55.0
    height_m: 5.0
    initial_air_volume_m3: 0.55
    minimum_air_volume_m3: 0.1
    flood_port: {area_m2: 0.8, effective_area_coefficient: 0.7, loss_coefficient: 1.5}
    vent: {area_m2: 0.05, discharges_to: sea, discharge: {model: isentropic, coefficient: 0.6}}
    bottle: {volume_m3: 2.5, pressure_bar: 250.0, temperature_K: 288.0}
    blow_valve: {throat_area_m2: 1.5e-3}
  - name: MBT3                     # forward starboard
    centroid_m: [22.0, 2.0, 0.0]
    volume_m3: 55.0
    height_m: 5.0
    initial_air_volume_m3: 0.55
    minimum_air_volume_m3: 0.1
    flood_port: {area_m2: 0.8, effective_area_coefficient: 0.7, loss_coefficient: 1.5}
    vent: {area_m2: 0.05, discharges_to: sea, discharge: {model: isentropic, coefficient: 0.6}}
    bottle: {volume_m3: 2.5, pressure_bar: 250.0, temperature_K: 288.0}
    blow_valve: {throat_area_m2: 1.5e-3}
  - name: MBT4                     # aft port
    centroid_m: [-22.0, -2.0, 0.0]
    volume_m3: 55.0
    height_m: 5.0
    initial_air_volume_m3: 0.55
    minimum_air_volume_m3: 0.1
    flood_port: {area_m2: 0.8, effective_area_coefficient: 0.7, loss_coefficient: 1.5}
    vent: {area_m2: 0.05, discharges_to: sea, discharge: {model: isentropic, coefficient: 0.6}}
    bottle: {volume_m3: 2.5, pressure_bar: 250.0, temperature_K: 288.0}
    blow_valve: {throat_area_m2: 1.5e-3}
  - name: MBT5                     # aft starboard
    centroid_m: [-22.0, 2.0, 0.0]
    volume_m3: 55.0
    height_m: 5.0
    initial_air_volume_m3: 0.55
    minimum_air_volume_m3: 0.1
    flood_port: {area_m2: 0.8, effective_area_coefficient: 0.7, loss_coefficient: 1.5}
    vent: {area_m2: 0.05, discharges_to: sea, discharge: {model: isentropic, coefficient: 0.6}}
    bottle: {volume_m3: 2.5, pressure_bar: 250.0, temperature_K: 288.0}
    blow_valve: {throat_area_m2: 1.5e-3}
  - name: MBT6                     # aft centreline
    centroid_m: [-29.0, 0.0, 0.0]
    volume_m3: 40.0
    height_m: 5.0
    initial_air_volume_m3: 0.40
    minimum_air_volume_m3: 0.1
    flood_port: {area_m2: 0.8, effective_area_coefficient: 0.7, loss_coefficient: 1.5}
    vent: {area_m2: 0.05, discharges_to: sea, discharge: {model: isentropic, coefficient: 0.6}}
    bottle: {volume_m3: 2.0, pressure_bar: 250.0, temperature_K: 288.0}
    blow_valve: {throat_area_m2: 1.5e-3}
