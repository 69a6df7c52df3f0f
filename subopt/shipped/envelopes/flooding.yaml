# The safe operating envelope of a flooded engine room (casualty/flooding.yaml): at every initial
# depth and speed, the largest breach from which the boat is still recovered to 10 m within its
# collapse depth and 45 deg of pitch, with the standard emergency blow after 10 s of detection,
# and with the optimal procedure (valves and planes planned from the detection on).
name: flooding
description: >-
  Largest recoverable breach in the engine room over depth 50-300 m x speed 1-6 m/s,
  standard procedure against optimal.
scenario: ../casualty/flooding.yaml
size:
  key: casualty[0].flooding.breach.area_m2
  range: [0.0, 0.5]
  tolerance: 0.01
axes:
  motion.initial.depth_m: {range: [50.0, 300.0], count: 6}
  motion.initial.speed_mps: {range: [1.0, 6.0], count: 5}
procedures: [standard, optimal]
