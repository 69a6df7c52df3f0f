# Flooding at 150 m: a sea-water pipe of the engine room fails (a 0.25 m hole, 0.05 m^2) and the
# crew blows the four midship tanks 10 s later, planes to rise, full speed. Is the boat
# recovered to 20 m before it passes its collapse depth or pitches beyond 45 deg? The standard
# procedure flies the schedules below from the detection; `subopt solve` plans the valves and
# both planes from the detection to the surface, knowing the flooding (docs/casualties.md).
name: flooding
description: >-
  A 0.05 m^2 breach in the engine room at 150 m and 3 m/s, detected after 10 s; then tanks
  2-5 blown fully, planes to rise and 150 rpm, to 20 m within 350 m and 45 deg.

vessel: generic_70m

motion:
  type: free
  initial:
    depth_m: 150.0
    speed_mps: 3.0

actuators:                   # the procedure from the detection (before it, on course)
  stern_planes_deg: -20.0    # as the paper's standard rise (section 4)
  bow_planes_deg: 20.0
  rudder_deg: 0.0
  propeller_rpm: 150.0       # the shaft's largest speed (docs/vessel.md)

valves:                      # the emergency blow: the paper's tanks 2-5 (section 4), fully open;
  MBT2: {blow: 1.0}          # blowing the end tanks 1 and 6 too pitches this boat bow down near
  MBT3: {blow: 1.0}          # the surface when it rises slowly (1-2 m/s), and it dives again
  MBT4: {blow: 1.0}
  MBT5: {blow: 1.0}

casualty:
  - flooding:
      compartment:           # placeholder: the after machinery space of a 70 m boat
        name: engine_room
        centroid_m: [-20.0, 0.0, 1.0]
        volume_m3: 300.0
        height_m: 4.0
      breach:                # in its floor: a 0.25 m sea-water pipe (placeholder)
        position_m: [-20.0, 0.0, 3.0]
        area_m2: 0.05
      at_s: 0.0

recovery:
  detection_delay_s: 10.0
  depth_max_m: 350.0         # placeholder collapse depth of the generic boat (docs/casualties.md)
  pitch_max_deg: 45.0        # placeholder: beyond it a crew cannot work the boat
  stop_depth_m: 20.0         # the hull model holds while submerged (docs/casualties.md)

simulation:
  duration_s: 300.0
  output_step_s: 0.1

# The optimal procedure: the valves of tanks 2-5 and both planes planned from the detection to
# the stop depth (a whole rise, free final time), the recovery's limits held soft.
optimisation:
  horizon_s: 30.0
  intervals: 20               # 1.5 s: the envelope solves this plan some hundred times
  collocation: {scheme: radau, degree: 2}
  controls: blow+vent
  valves:
    MBT2: {blow: [0, 1], vent: [0, 1]}
    MBT3: {blow: [0, 1], vent: [0, 1]}
    MBT4: {blow: [0, 1], vent: [0, 1]}
    MBT5: {blow: [0, 1], vent: [0, 1]}
  actuators:                 # within the vessel's actuator_limits (35 deg, 2.32 deg/s)
    stern_planes_deg: {bounds: [-25, 25], rate_deg_s: 2.32}
    bow_planes_deg: {bounds: [-25, 25], rate_deg_s: 2.32}
  after_horizon: constrain   # to the stop depth in the NLP
  after_intervals: 12
  constraints:
    back_off_deg: 1.0         # the plan aims 1 deg inside the recovery's pitch limit: on this
  objective:                  # grid its re-simulation pitches up to ~1 deg more than the NLP
    roll: 1.0
    effort: 0.1
    rate: 0.1
    actuator_rate: 1.0
    actuator_effort: 0.1
    time: 0.01
