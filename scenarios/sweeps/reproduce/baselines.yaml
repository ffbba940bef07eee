# `lidar-esc reproduce`, the other readings of the thesis's methods on the wooden door at the
# ODs of Tables 5.5 to 5.9: no-lookup (thesis-facts' ESC-only: the deployed loop without its
# look-up), thesis-0.5s (the deployed ESC updating every 0.5 s) and algorithm1 (the thesis
# text's switching, with its chosen delta_1), ten seeds = 120 runs.
description: Experiment I, the other readings of the baselines.
base: ../../experiment1/model-guided_wooden_door_od0.yaml
grid:
  sensor.od: [0.0, 0.6, 1.3, 1.9]
  method:
    no-lookup: {esc.method: no-lookup, pid.controller: thesis-deployed, ei.weights: thesis}
    thesis-0.5s: {esc.method: thesis-0.5s, pid.controller: thesis-deployed, ei.weights: thesis}
    algorithm1: {esc.method: algorithm1, pid.controller: thesis-deployed, ei.weights: thesis}
  seed: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]
random:
  seed: 2026
  per: [seed]
  axes:
    esc.dither_phase: {uniform: [0.0, 6.283185]}
report:
  x: sensor.od
  group: method
  metrics: [settling_time_trend_s, final_mean_cost, final_mean_range_m]
