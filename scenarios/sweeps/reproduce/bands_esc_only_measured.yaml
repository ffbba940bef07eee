# `lidar-esc reproduce`, Experiment I's Tables 5.5 to 5.9 as bands over what the thesis does not
# give (models/identification.py), the ESC-only runs: the plant gain within the
# interval that the ESC-only rows of Tables 5.7 to 5.9 identify (two strata).
# Every band sweep draws the same unknowns at each start and seed (random.per): the start
# (0.8 to 4.7 m, 8 starts), the dither phase, the beam intensity noise
# (0 to 0.215) and the PSD limit (4.56 to 5 m). 144 runs of 300 s.
description: Experiment I, Tables 5.5 to 5.9 over their unknowns (esc-only-measured, identified plant).
base: ../../experiment1/model-guided_wooden_door_od0.yaml
grid:
  plant:
    od0-identified1: {sensor.od: 0.0, sensor.gain: 1.01593}
    od0-identified2: {sensor.od: 0.0, sensor.gain: 1.02490}
    od0.6-identified1: {sensor.od: 0.6, sensor.gain: 1.06912}
    od0.6-identified2: {sensor.od: 0.6, sensor.gain: 1.07220}
    od1.9-identified1: {sensor.od: 1.9, sensor.gain: 1.13539}
    od1.9-identified2: {sensor.od: 1.9, sensor.gain: 1.17132}
  carrier.x0: [9.2, 8.643, 8.086, 7.529, 6.971, 6.414, 5.857, 5.3]
  method:
    esc-only-measured: {esc.method: esc-only-measured, pid.controller: thesis-esc-only, ei.weights: thesis}
  seed: [1, 2, 3]
random:
  seed: 2024
  per: [carrier.x0, seed]
  axes:
    esc.dither_phase: {uniform: [0.0, 6.283185]}
    sensor.intensity_noise: {uniform: [0.0, 0.215]}
    sensor.psd_limit_m: {uniform: [4.56, 5]}
report:
  x: plant
  group: method
  metrics: [settling_time_trend_s, final_mean_esc_cost, final_mean_range_m]
