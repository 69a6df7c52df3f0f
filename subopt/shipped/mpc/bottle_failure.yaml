# The standard emergency rise, re-planned every second in closed loop, when MBT3's blow valve
# fails shut at 5 s (MBT3 is the forward starboard tank of the generic boat, docs/vessel.md).
# The plant is otherwise the controller's model.
name: bottle_failure
description: >-
  Emergency rise from 100 m at 2 m/s with the valves of tanks 2-5 re-planned every second;
  MBT3's blow valve fails shut at 5 s.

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
  faults:
    - {tank: MBT3, valve: blow, fails: shut, at_s: 5.0}

mpc:
  scheme: full
  interval_s: 1.0
  horizon: shrinking
  knows_faults: true
