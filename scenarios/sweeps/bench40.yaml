# A 40-run sweep (two ODs x two methods x 10 seeds, 300 s Experiment I runs): the sweep
# `make bench` times with one and two workers, and a quick check of a new cluster.
description: Benchmark sweep, 40 Experiment I runs of 300 s.
base: ../experiment1/model-guided_wooden_door_od0.yaml
grid:
  sensor.od: [0.6, 1.9]
  method:
    model-guided: {esc.method: thesis-deployed, pid.controller: thesis-deployed}
    improved: {esc.method: improved, pid.controller: pid}
  seed: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]
random:
  seed: 2026
  per: [seed]
  axes:
    carrier.x0: {uniform: [6.0, 9.0]}
report:
  x: sensor.od
  group: method
  metrics: [settling_time_s, final_mean_cost, final_mean_range_m]
