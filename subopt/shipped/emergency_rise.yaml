# The standard emergency rise of Font, Murillo & Garcia (2011), section 4, scenario 1
# (restated in docs/model.md, last section), on the default generic boat.
name: emergency_rise
description: >-
  Standard emergency rise from 100 m at 2 m/s: stern planes -20 deg, bow planes +20 deg,
  150 rpm, tanks 2-5 blown at half aperture from t = 0, vents shut, until 10 m depth.

vessel: generic_70m

motion:
  type: free
  initial:
    depth_m: 100.0          # paper section 4
    speed_mps: 2.0          # paper section 4
actuators:
  stern_planes_deg: -20.0   # paper section 4
  bow_planes_deg: 20.0      # paper section 4
  rudder_deg: 0.0
  propeller_rpm: 150.0      # paper section 4

valves:                     # paper scenario 1: tanks 2-5 at s = 0.5 from t = 0, vents shut
  MBT2: {blow: 0.5}
  MBT3: {blow: 0.5}
  MBT4: {blow: 0.5}
  MBT5: {blow: 0.5}

stop:
  depth_m: 10.0             # paper: simulated until the vessel reaches 10 m depth

simulation:
  duration_s: 300.0         # a cap; the stop depth ends the run
  output_step_s: 0.1

# The paper's scenario 2: the valves of tanks 2-5 optimised on [0, 30] s from scenario 1's
# controls; after 30 s they return to scenario 1's values and the run goes on to 10 m.
optimisation:
  horizon_s: 30.0             # paper section 4
  intervals: 30               # 1 s control intervals (the valves act on ~1 s)
  transcription: collocation
  collocation: {scheme: radau, degree: 2}   # as accurate as 3 here (settings.py, degree)
  controls: blow+vent
  valves:                     # paper: "the aperture of blowing and venting valves of each of the tanks"
    MBT2: {blow: [0, 1], vent: [0, 1]}
    MBT3: {blow: [0, 1], vent: [0, 1]}
    MBT4: {blow: [0, 1], vent: [0, 1]}
    MBT5: {blow: [0, 1], vent: [0, 1]}
  constraints:
    pitch_max_deg: 25.0       # paper: pitch "never above 25 degrees"
  objective:
    roll: 1.0                 # paper (c): roll as close as possible to zero
    effort: 0.1               # regularisation: without it blow and vent of one tank trade freely
    rate: 0.1                 # regularisation of the valve rates
  after_horizon: simulate     # the paper's rule; 'constrain' puts that phase in the NLP
