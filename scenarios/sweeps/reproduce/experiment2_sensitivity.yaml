# `lidar-esc reproduce`, Experiment II's sensitivity: model-guided in the corridor with each
# value that was chosen from an outcome sentence, or that a source only brackets, moved (see
# SENSITIVITY in scenarios/generate.py), at the table ODs, seed 1: 28 runs of 150 s.
description: Experiment II, how each corridor verdict moves with each chosen value.
base: ../../experiment2/model-guided_corridor.yaml
grid:
  sensor.od: [0.0, 0.6, 1.3, 1.9]
  method:
    model-guided: {esc.method: thesis-deployed, pid.controller: thesis-deployed, ei.weights: thesis}
  case:
    wall-65%: {sensor.layout: "10:white_wall*0.8125:-100:6.4;9.6:matte_metal:6.4:6.9;10:white_wall*0.8125:6.9:8;10:smooth_metal:8:8.9;10:wood_wall_mix:8.9:100"}
    wall-100%: {sensor.layout: "10:white_wall*1.25:-100:6.4;9.6:matte_metal:6.4:6.9;10:white_wall*1.25:6.9:8;10:smooth_metal:8:8.9;10:wood_wall_mix:8.9:100"}
    bin-40%: {sensor.layout: "10:white_wall:-100:6.4;9.6:matte_metal*3.333:6.4:6.9;10:white_wall:6.9:8;10:smooth_metal:8:8.9;10:wood_wall_mix:8.9:100"}
    smooth-metal-x0.2: {sensor.layout: "10:white_wall:-100:6.4;9.6:matte_metal:6.4:6.9;10:white_wall:6.9:8;10:smooth_metal*0.2:8:8.9;10:wood_wall_mix:8.9:100"}
    smooth-metal-x2: {sensor.layout: "10:white_wall:-100:6.4;9.6:matte_metal:6.4:6.9;10:white_wall:6.9:8;10:smooth_metal*2:8:8.9;10:wood_wall_mix:8.9:100"}
    bin-1m-earlier: {sensor.layout: "10:white_wall:-100:5.4;9.6:matte_metal:5.4:5.9;10:white_wall:5.9:8;10:smooth_metal:8:8.9;10:wood_wall_mix:8.9:100"}
    bin-1m-later: {sensor.layout: "10:white_wall:-100:7.4;9.6:matte_metal:7.4:7.9;10:white_wall:7.9:8;10:smooth_metal:8:8.9;10:wood_wall_mix:8.9:100"}
  seed: [1]
random:
  seed: 2026
  per: [seed]
  axes:
    esc.dither_phase: {uniform: [0.0, 6.283185]}
report:
  x: sensor.od
  group: case
  metrics: [final_mean_cost]
