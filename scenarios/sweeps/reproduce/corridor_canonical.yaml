# `lidar-esc reproduce`, Experiment II: the canonical corridor file as it is (its own values,
# seed 1), one draw of the unknowns corridor_forecast.yaml draws: 1 run of 150 s.
description: Experiment II, the canonical corridor as its file runs it.
base: ../../experiment2/model-guided_corridor.yaml
grid:
  sensor.od: [0.0]
  method:
    model-guided: {esc.method: thesis-deployed, pid.controller: thesis-deployed, ei.weights: thesis}
  seed: [1]
report:
  x: method
  group: method
  metrics: [smooth_metal_passed_s, final_mean_cost]
