# The standard emergency rise in closed loop on a boat that is not the model: the sail's roll
# coefficient K'vw is 0.1 instead of 0 (within the tens of percent the coefficients are
# uncertain by), the boat starts 1 deg heeled and 3 m deeper, a heeling moment of 2 MN m acts
# over the first 30 s (a beam sea's mean moment, for example), and the measurements are noisy.
name: mismatch
description: >-
  Emergency rise from 100 m at 2 m/s re-planned every second on a plant whose K'vw, initial
  roll and depth, and a heeling moment differ from the controller's model.

vessel: generic_70m

motion:
  type: free
  initial: {depth_m: 100.0, speed_mps: 2.0}    # paper section 4
actuators: {stern_planes_deg: -20.0, bow_planes_deg: 20.0, rudder_deg: 0.0, propeller_rpm: 150.0}
valves:
  MBT2: {blow: 0.5}
  MBT3: {blow: 0.5}
  MBT4: {blow: 0.5}
  MBT5: {blow: 0.5}
stop: {depth_m: 10.0}
simulation: {duration_s: 300.0, output_step_s: 0.1}

optimisation:
  horizon_s: 30.0
  intervals: 30
  collocation: {scheme: radau, degree: 2}
  valves:
    MBT2: {blow: [0, 1], vent: [0, 1]}
    MBT3: {blow: [0, 1], vent: [0, 1]}
    MBT4: {blow: [0, 1], vent: [0, 1]}
    MBT5: {blow: [0, 1], vent: [0, 1]}
  constraints: {pitch_max_deg: 25.0}
  objective: {roll: 1.0, effort: 0.1, rate: 0.1}

plant:
  vessel: {file: generic_70m, scaled_coefficients: {K_vw: 0.1}}
  initial: {roll_deg: 1.0, depth_m: 103.0}
  disturbance:
    - {roll_moment_Nm: 2.0e6, from_s: 0.0, to_s: 30.0}
  noise: {roll_deg: 0.05, pitch_deg: 0.05, depth_m: 0.05, seed: 1}

mpc:
  scheme: full
  interval_s: 1.0
  horizon: shrinking
