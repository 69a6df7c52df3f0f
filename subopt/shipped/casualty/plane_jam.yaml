# A stern-plane jam at speed: at 100 m and 6 m/s the stern planes run away to 20 deg of dive
# (a hydraulic runaway, at the gear's rate) and stay there. The crew reacts after 5 s: way off
# (the shaft stopped), bow planes to rise, every main ballast tank blown. Does the boat stop its
# dive before its collapse depth and come back to 20 m within 45 deg of pitch? `subopt solve`
# plans the valves and the bow planes from the detection on (docs/casualties.md).
name: plane_jam
description: >-
  Stern planes jammed at 20 deg dive at 100 m and 6 m/s, detected after 5 s; then way off,
  bow planes to rise and every main ballast tank blown, to 20 m within 350 m and 45 deg.

vessel: generic_70m

motion:
  type: free
  initial:
    depth_m: 100.0
    speed_mps: 6.0

actuators:                   # the procedure from the detection (before it, on course)
  stern_planes_deg: 0.0      # jammed: the casualty takes them
  bow_planes_deg: 20.0       # to rise, as the paper's standard rise (section 4)
  rudder_deg: 0.0
  propeller_rpm: 0.0         # way off: the shaft stopped

valves:                      # the emergency blow: every tank, blow valves fully open
  MBT1: {blow: 1.0}
  MBT2: {blow: 1.0}
  MBT3: {blow: 1.0}
  MBT4: {blow: 1.0}
  MBT5: {blow: 1.0}
  MBT6: {blow: 1.0}

casualty:
  - plane_jam: {planes: stern, angle_deg: 20.0, at_s: 0.0}   # positive: trailing edge down, dive

recovery:
  detection_delay_s: 5.0
  depth_max_m: 350.0         # placeholder collapse depth of the generic boat (docs/casualties.md)
  pitch_max_deg: 45.0
  stop_depth_m: 20.0

simulation:
  duration_s: 300.0
  output_step_s: 0.1

# The optimal procedure: every valve and the bow planes planned from the detection to the stop
# depth (the stern planes are jammed; the shaft follows its schedule).
optimisation:
  horizon_s: 30.0
  intervals: 30
  collocation: {scheme: radau, degree: 2}
  controls: blow+vent
  valves:
    MBT1: {blow: [0, 1], vent: [0, 1]}
    MBT2: {blow: [0, 1], vent: [0, 1]}
    MBT3: {blow: [0, 1], vent: [0, 1]}
    MBT4: {blow: [0, 1], vent: [0, 1]}
    MBT5: {blow: [0, 1], vent: [0, 1]}
    MBT6: {blow: [0, 1], vent: [0, 1]}
  actuators:
    bow_planes_deg: {bounds: [-25, 25], rate_deg_s: 2.32}
  after_horizon: constrain
  after_intervals: 20
  constraints:
    back_off_deg: 0.1
  objective:
    roll: 1.0
    effort: 0.1
    rate: 0.1
    actuator_rate: 1.0
    actuator_effort: 0.1
    time: 0.01
