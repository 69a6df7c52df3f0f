# The roll instability of small and medium submarines in a buoyant rise (Watt 2007; docs/vessel.md): the standard emergency rise of emergency_rise.yaml on the
# default boat given a sail-like roll coefficient K'vw > 0.
#
# A boat heeled by phi while rising sees v w with the sign of phi, so K'vw > 0 is destabilising.
# Quasi-steady threshold (docs/vessel.md, linearised): (rho/2) L^3 K'vw w^2 > W BG. In this rise
# the body sees w ~ -0.7 m/s, so with (rho/2) L^3 = 1.758e8 kg and W BG = 1.177e7 N m the
# threshold is K'vw ~ 0.14. The value 0.2 lies above it (it is NPS's magnitude, 0.19, rounded,
# with the sail's sign): the propeller's heel of ~3 deg grows to ~30 deg before 10 m depth.
name: roll_instability
description: >-
  Standard emergency rise with a sail-like K'vw = +0.2 (above the quasi-steady threshold ~0.14):
  the heel grows from the propeller's ~3 deg to ~30 deg.

vessel:
  file: generic_70m
  scaled_coefficients:
    K_vw: 0.2               # sail-like (positive), above the threshold derived above

motion:
  type: free
  initial: {depth_m: 100.0, speed_mps: 2.0}   # paper section 4
actuators:
  stern_planes_deg: -20.0   # paper section 4
  bow_planes_deg: 20.0
  propeller_rpm: 150.0
valves:
  MBT2: {blow: 0.5}
  MBT3: {blow: 0.5}
  MBT4: {blow: 0.5}
  MBT5: {blow: 0.5}
stop:
  depth_m: 10.0
simulation:
  duration_s: 300.0
  output_step_s: 0.1
