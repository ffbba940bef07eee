# `lidar-esc reproduce`, Experiment I (thesis 5.3.1): three methods x two targets x seven ODs
# x ten seeds = 420 runs of 300 s from the documented start of the base scenario (1.0 m).
# Each seed draws a dither phase, the same in every sweep of the reproduction (the robot's
# dither ran on the ROS clock).
description: Experiment I, the three methods on both targets at every OD.
base: ../../experiment1/model-guided_wooden_door_od0.yaml
grid:
  sensor.od: [0.0, 0.2, 0.6, 0.8, 1.3, 1.5, 1.9]
  sensor.target: [wooden_door, white_paper]
  method:
    model-guided: {esc.method: thesis-deployed, pid.controller: thesis-deployed, ei.weights: thesis}
    esc-only: {esc.method: esc-only, pid.controller: thesis-esc-only, ei.weights: thesis}
    improved: {esc.method: improved, pid.controller: pid, ei.weights: thesis}
  seed: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]
random:
  seed: 2026
  per: [seed]
  axes:
    esc.dither_phase: {uniform: [0.0, 6.283185]}
report:
  x: sensor.od
  group: method
  metrics: [settling_time_trend_s, time_to_optimum_s, final_mean_cost, final_mean_range_m]
