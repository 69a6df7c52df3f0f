# The standard emergency rise planned to the stop depth: the valves of tanks 2-5 on the
# paper's 30 s horizon and both planes over the whole rise, pitch at most 25 deg to 10 m.
# The paper's optimum (emergency_rise.yaml) holds 25 deg only on its horizon: after it, its
# rule (valves back to 0.5, planes at -20/+20 deg) lets the pitch climb to 33.6 deg before
# 10 m. With the valves alone that phase cannot hold 25 deg (README, "Results"); with the
# planes free, rate-limited, it can.
name: emergency_rise_whole
description: >-
  Emergency rise from 100 m at 2 m/s to 10 m, as the paper's scenario 1, with the valves of
  tanks 2-5 optimised on [0, 30] s and the stern and bow planes over the whole rise (at most
  25 deg, 2 deg/s), pitch at most 25 deg to the stop depth, free final time.

vessel: generic_70m

motion:
  type: free
  initial:
    depth_m: 100.0          # paper section 4
    speed_mps: 2.0          # paper section 4
actuators:                  # the schedules the planes start from (paper section 4)
  stern_planes_deg: -20.0
  bow_planes_deg: 20.0
  rudder_deg: 0.0
  propeller_rpm: 150.0

valves:                     # paper scenario 1: tanks 2-5 at s = 0.5 from t = 0, vents shut;
  MBT2: {blow: 0.5}         # after the horizon the valves return to these (the paper's rule)
  MBT3: {blow: 0.5}
  MBT4: {blow: 0.5}
  MBT5: {blow: 0.5}

stop:
  depth_m: 10.0

simulation:
  duration_s: 300.0
  output_step_s: 0.1

optimisation:
  horizon_s: 30.0             # the valves' window, as the paper's scenario 2
  intervals: 30
  collocation: {scheme: radau, degree: 2}
  controls: blow+vent
  valves:
    MBT2: {blow: [0, 1], vent: [0, 1]}
    MBT3: {blow: [0, 1], vent: [0, 1]}
    MBT4: {blow: [0, 1], vent: [0, 1]}
    MBT5: {blow: [0, 1], vent: [0, 1]}
  actuators:                  # within the vessel's actuator_limits (35 deg, 2.32 deg/s)
    stern_planes_deg: {bounds: [-25, 25], rate_deg_s: 2.0}
    bow_planes_deg: {bounds: [-25, 25], rate_deg_s: 2.0}
  after_horizon: constrain    # the run from 30 s to 10 m in the NLP: free final time
  after_intervals: 20
  constraints:
    pitch_max_deg: 25.0       # paper: pitch "never above 25 degrees", here to 10 m
    back_off_deg: 0.1         # the NLP's smoothed model pitches ~0.1 deg below the re-simulation
  objective:
    roll: 1.0                 # paper (c): roll as close as possible to zero
    effort: 0.1               # as emergency_rise.yaml
    rate: 0.1
    actuator_rate: 1.0        # regularisation: without it the planes' rates trade freely
    actuator_effort: 0.1
    time: 0.01                # per second to 10 m: without it the rise may dawdle (a 97 s
                              # local optimum, pitch well under the limit)
