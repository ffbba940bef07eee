# `lidar-esc reproduce`, the environment change (OD 0 -> 1.3 -> 1.9 mid-run): the three
# methods, ten seeds = 30 runs of 180 s.
description: The environment change, OD 0 -> 1.3 -> 1.9.
base: ../../envchange/model-guided.yaml
grid:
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
  x: method
  group: method
  metrics: [final_mean_cost]
