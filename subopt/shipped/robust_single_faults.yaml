# The standard emergency rise (Font, Murillo & Garcia 2011, section 4, scenario 1), planned
# once against every single valve failure of the boat: each of the 8 free valves (the blow and
# vent of tanks 2-5) failed shut, open or stuck from the start, 24 cases, and the nominal boat.
# `worst` minimises the largest case objective; the nominal case may cost at most 25 % more
# than the nominal optimum (nominal_regret_max). The pitch limit is soft: with it hard the plan
# has no answer (MBT5's blow shut from the start pitches the boat past 25 deg unless the other
# cases give up theirs), so the plan is the least violating one and says by how much. 25 cases:
# solved case by case (robust.method auto), on a local Dask cluster from the command line
# (docs/solving.md, Robust plans).
name: robust_single_faults
description: >-
  Emergency rise from 100 m at 2 m/s with one valve schedule for tanks 2-5 that holds up when
  any one blow or vent valve fails shut, open or stuck from the start.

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

# The paper's scenario 2, robust: the valves of tanks 2-5 optimised on [0, 30] s for all 25
# boats at once; after 30 s they return to scenario 1's values.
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
    soft: [pitch]             # no one plan holds 25 deg on every failed boat: the least violating
    soft_weight: 10.0         # per degree past it: a degree of pitch weighs as much as the roll
  objective:
    roll: 1.0                 # paper (c): roll as close as possible to zero
    effort: 0.1               # regularisation: without it blow and vent of one tank trade freely
    rate: 0.1                 # regularisation of the valve rates
  after_horizon: simulate     # the paper's rule; 'constrain' puts that phase in the NLP
  robust:
    cases: [nominal, single_faults]   # single_faults: every free valve x {shut, open, stuck} from 0 s
    combine: worst
    nominal_regret_max: 0.25
