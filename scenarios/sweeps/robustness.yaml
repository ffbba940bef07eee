# Robustness sweep (issue 7): seven ODs x two targets x three methods x 10 seeds = 420 runs of
# Experiment I (300 s each). Each seed starts at a random range, uniform 1 to 4 m from the
# target (carrier.x0 in [6, 9] m with the target at 10 m), with a random dither phase, both the
# same for every OD, target and method. Run it with `make sweep` or
#   lidar-esc sweep scenarios/sweeps/robustness.yaml --out runs/sweeps/robustness
description: >-
  Experiment I robustness: the three methods over every OD and both targets, 10 noise seeds
  each, from a random start range (1 to 4 m) shared by all methods.
base: ../experiment1/model-guided_wooden_door_od0.yaml
grid:
  sensor.od: [0.0, 0.2, 0.6, 0.8, 1.3, 1.5, 1.9]
  sensor.target: [wooden_door, white_paper]
  method:
    model-guided: {esc.method: thesis-deployed, pid.controller: thesis-deployed}
    esc-only: {esc.method: esc-only, pid.controller: thesis-esc-only}
    improved: {esc.method: improved, pid.controller: pid}
  seed: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]
random:
  seed: 2026
  per: [seed]
  axes:
    carrier.x0: {uniform: [6.0, 9.0]}
    esc.dither_phase: {uniform: [0.0, 6.283185]}  # the robot's dither ran on the ROS clock
report:
  x: sensor.od
  group: method
  metrics: [settling_time_s, time_to_optimum_s, final_mean_cost, final_mean_range_m,
            valid_fraction, ei_accuracy]
