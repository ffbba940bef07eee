# `lidar-esc reproduce`, Experiment II (thesis 5.3.2): the corridor for the three methods at
# seven ODs, three seeds = 63 runs of 150 s.
description: Experiment II, the corridor.
base: ../../experiment2/model-guided_corridor.yaml
grid:
  sensor.od: [0.0, 0.2, 0.6, 0.8, 1.3, 1.5, 1.9]
  method:
    model-guided: {esc.method: thesis-deployed, pid.controller: thesis-deployed, ei.weights: thesis}
    esc-only: {esc.method: esc-only, pid.controller: thesis-esc-only, ei.weights: thesis}
    improved: {esc.method: improved, pid.controller: pid, ei.weights: thesis}
  seed: [1, 2, 3]
random:
  seed: 2026
  per: [seed]
  axes:
    esc.dither_phase: {uniform: [0.0, 6.283185]}
report:
  x: sensor.od
  group: method
  metrics: [final_mean_cost, valid_fraction]
