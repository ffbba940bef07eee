# Settling time against the start range (issue 4's discussion): model-guided and both readings
# of the ESC-only baseline at the four ODs of thesis Table 5.5, from 1 to 4.5 m, 3 seeds each
# (288 runs of 300 s). Run it with
#   lidar-esc sweep scenarios/sweeps/start_range.yaml --out runs/sweeps/start_range
description: >-
  Table 5.5's settling time against the start range: model-guided, esc-only (the robot's
  ESC-only code) and no-lookup (the deployed loop without the look-up).
base: ../experiment1/model-guided_wooden_door_od0.yaml
grid:
  sensor.od: [0.0, 0.6, 1.3, 1.9]
  method:
    model-guided: {esc.method: thesis-deployed, pid.controller: thesis-deployed}
    esc-only: {esc.method: esc-only, pid.controller: thesis-esc-only}
    no-lookup: {esc.method: no-lookup, pid.controller: thesis-deployed}
  carrier.x0: [5.5, 6.0, 6.5, 7.0, 7.5, 8.0, 8.5, 9.0]
  seed: [1, 2, 3]
random:  # one dither phase per seed (the robot's dither ran on the ROS clock)
  seed: 2026
  per: [seed]
  axes:
    esc.dither_phase: {uniform: [0.0, 6.283185]}
report:
  x: carrier.x0
  group: method
  metrics: [settling_time_s, final_mean_cost]
