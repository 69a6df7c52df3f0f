# The emergency rise from a 3 x 3 grid of initial depth and speed, each solved: how the
# optimum's roll and pitch depend on where the rise begins. docs/sweeps.md.
name: depth_speed
scenario: ../emergency_rise.yaml
job: solve
vary:
  motion.initial.depth_m: [80.0, 100.0, 120.0]
  motion.initial.speed_mps: [1.5, 2.0, 2.5]
