# 64 rises off the nominal one: the roll coupling K'vw, the initial depth and speed uncertain,
# with and without a failed bottle (MBT3's blow valve shut from the start). On each case the
# nominal plan (the base scenario's optimum) is evaluated, and the case is solved again for its
# own boat (the fault known): the summary shows what re-planning buys. docs/sweeps.md.
name: uncertainty
scenario: ../emergency_rise.yaml
job: [evaluate, solve]
plan: nominal
samples: 32
seed: 1
vary:
  # the roll coupling K'vw: 0 in the default boat (docs/vessel.md); above the quasi-steady
  # threshold of about 0.14 the heel grows (scenarios/roll_instability.yaml: 0.2); the spread
  # here, std 0.05, stays below it
  vessel.scaled_coefficients.K_vw: {normal: {mean: 0.0, std: 0.05}}
  motion.initial.depth_m: {uniform: [90.0, 110.0]}
  motion.initial.speed_mps: {uniform: [1.5, 2.5]}
faults:
  - none
  - {tank: MBT3, valve: blow, fails: shut, at_s: 0.0}
