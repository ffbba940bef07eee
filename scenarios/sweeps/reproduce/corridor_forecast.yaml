# `lidar-esc reproduce`, Experiment II: the canonical corridor (OD 0, its start) as a forecast
# over what the thesis does not give (models/identification.py): 60 draws for
# model-guided and improved = 120 runs of 150 s, all run whatever --seeds and --od select.
# Each draw (random.per: seed, so both methods meet it) is a noise seed and
# - the dither phase, 0 to 2 pi: the robot's sin(w t) ran on the ROS clock;
# - the PSD limit, 4.56 to 5 m: Table 5.2 keeps 20 points to 4.5 m (the outer beams reach
#   4.56 m), thesis 4.3.2 and 5.1: the LS02A "can reach 5 m";
# - the beam intensity noise, 0 to 0.215: the bound the scatter of the ESC-only rows gives;
# - the plant gain, 0.95419 to 1.08767: the gain the ESC-only rows identify at OD 0 times a
#   session ratio within the difference the tables state between two experiments
#   (model_guided_gain): Experiment II ran in a session of its own, and no table is from it.
description: Experiment II, the canonical corridor over its unknowns.
base: ../../experiment2/model-guided_corridor.yaml
grid:
  sensor.od: [0.0]
  method:
    model-guided: {esc.method: thesis-deployed, pid.controller: thesis-deployed, ei.weights: thesis}
    improved: {esc.method: improved, pid.controller: pid, ei.weights: thesis}
  seed: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 37, 38, 39, 40, 41, 42, 43, 44, 45, 46, 47, 48, 49, 50, 51, 52, 53, 54, 55, 56, 57, 58, 59, 60]
random:
  seed: 2036
  per: [seed]
  axes:
    esc.dither_phase: {uniform: [0.0, 6.283185]}
    sensor.psd_limit_m: {uniform: [4.56, 5]}
    sensor.intensity_noise: {uniform: [0.0, 0.215]}
    sensor.gain: {uniform: [0.95419, 1.08767]}
report:
  x: method
  group: method
  metrics: [smooth_metal_passed_s, final_mean_cost]
