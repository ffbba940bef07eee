# Model mismatch (issue 13): the true plant differs from the controllers' off-line model
# (Tables 5.1, 5.2 and the EI network) the way a real robot meets it. The calibrated plant and
# 11 mismatches run at OD 0.6 and OD 1.5 on the wooden door from the 1.0 m start of the
# Experiment I scenario files, for the three methods and five seeds: 12 x 2 x 3 x 5 = 360 runs
# of 300 s. Every method runs the thesis's own EI network by default; the our-classifier case
# gives every method the network trained here (the case axis comes after the method axis, so
# its setting wins). `lidar-esc reproduce` runs the same plan for its model-mismatch section;
# on its own:
#   lidar-esc sweep scenarios/sweeps/mismatch.yaml --out runs/sweeps/mismatch
description: >-
  Model mismatch: unknown reflectivity, a sensor gain and a response exponent off their
  calibration, fog, and the network trained here in place of the thesis's.
base: ../experiment1/model-guided_wooden_door_od0.yaml
grid:
  sensor.od: [0.6, 1.5]
  method:
    model-guided: {esc.method: thesis-deployed, pid.controller: thesis-deployed, ei.weights: thesis}
    esc-only: {esc.method: esc-only, pid.controller: thesis-esc-only, ei.weights: thesis}
    improved: {esc.method: improved, pid.controller: pid, ei.weights: thesis}
  case:
    calibrated: {ei.weights: thesis}  # the nominal plant: every method as the method axis sets it
    reflectivity-0.3x: {sensor.reflectivity: 0.3}
    reflectivity-0.5x: {sensor.reflectivity: 0.5}
    reflectivity-2x: {sensor.reflectivity: 2.0}
    gain-0.8: {sensor.gain: 0.8}
    gain-1.2: {sensor.gain: 1.2}
    exponent-b-0.2: {sensor.exponent_shift: -0.2}
    exponent-b+0.2: {sensor.exponent_shift: 0.2}
    fog-3m: {sensor.visibility_m: 3.0}
    fog-6m: {sensor.visibility_m: 6.0}
    fog-12m: {sensor.visibility_m: 12.0}
    our-classifier: {ei.weights: lidar-esc}
  seed: [1, 2, 3, 4, 5]
random:
  seed: 2026
  per: [seed]
  axes:
    esc.dither_phase: {uniform: [0.0, 6.283185]}  # the robot's dither ran on the ROS clock
report:
  x: case
  group: method
  metrics: [time_to_optimum_s, final_mean_cost, final_mean_range_m, true_optimal_range_m]
