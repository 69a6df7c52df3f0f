# The standard emergency rise, planned once for four boats at once: the nominal one, MBT3's
# blow valve (forward starboard, docs/vessel.md) failed shut from the start, MBT4's vent
# (aft port) stuck from the start, and a boat whose roll damping is off (K_vw = 0.1, a scaled
# coefficient of docs/vessel.md). One valve schedule; each boat its own trajectory and its own
# pitch limit. `worst` minimises the largest case objective; the nominal case may cost at
# most 25 % more than the nominal optimum (nominal_regret_max).
name: robust_rise
description: >-
  Emergency rise from 100 m at 2 m/s with one valve schedule for tanks 2-5 that holds up when
  MBT3's blow fails shut, MBT4's vent sticks, or the roll damping is off.

vessel: generic_70m

motion:
  type: free
  initial: {depth_m: 100.0, speed_mps: 2.0}    # paper section 4
actuators: {stern_planes_deg: -20.0, bow_planes_deg: 20.0, rudder_deg: 0.0, propeller_rpm: 150.0}
valves:                                        # paper scenario 1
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
  robust:
    cases:
      - nominal
      - {faults: [{tank: MBT3, valve: blow, fails: shut, at_s: 0.0}]}
      - {faults: [{tank: MBT4, valve: vent, fails: stuck, at_s: 0.0}]}
      - {vessel: {scaled_coefficients: {K_vw: 0.1}}}
    combine: worst
    nominal_regret_max: 0.25
