# `lidar-esc reproduce`, Experiment I's Tables 5.5 to 5.9 as bands over what the thesis does not
# give (models/identification.py), the model-guided runs: the plant gain within
# the identified gain times the session ratio that the other ODs' rows bound
# (models.identification.model_guided_gain, four strata).
# Every band sweep draws the same unknowns at each start and seed (random.per): the start
# (0.8 to 4.7 m, 8 starts), the dither phase, the beam intensity noise
# (0 to 0.215) and the PSD limit (4.56 to 5 m). 384 runs of 300 s.
description: Experiment I, Tables 5.5 to 5.9 over their unknowns (model-guided, session plant).
base: ../../experiment1/model-guided_wooden_door_od0.yaml
grid:
  plant:
    od0-session1: {sensor.od: 0.0, sensor.gain: 0.97087}
    od0-session2: {sensor.od: 0.0, sensor.gain: 1.00424}
    od0-session3: {sensor.od: 0.0, sensor.gain: 1.03761}
    od0-session4: {sensor.od: 0.0, sensor.gain: 1.07098}
    od0.6-session1: {sensor.od: 0.6, sensor.gain: 1.02306}
    od0.6-session2: {sensor.od: 0.6, sensor.gain: 1.05491}
    od0.6-session3: {sensor.od: 0.6, sensor.gain: 1.08676}
    od0.6-session4: {sensor.od: 0.6, sensor.gain: 1.11860}
    od1.3-session1: {sensor.od: 1.3, sensor.gain: 1.00903}
    od1.3-session2: {sensor.od: 1.3, sensor.gain: 1.04665}
    od1.3-session3: {sensor.od: 1.3, sensor.gain: 1.08428}
    od1.3-session4: {sensor.od: 1.3, sensor.gain: 1.12190}
    od1.9-session1: {sensor.od: 1.9, sensor.gain: 1.08144}
    od1.9-session2: {sensor.od: 1.9, sensor.gain: 1.13069}
    od1.9-session3: {sensor.od: 1.9, sensor.gain: 1.17993}
    od1.9-session4: {sensor.od: 1.9, sensor.gain: 1.22917}
  carrier.x0: [9.2, 8.643, 8.086, 7.529, 6.971, 6.414, 5.857, 5.3]
  method:
    model-guided: {esc.method: thesis-deployed, pid.controller: thesis-deployed, ei.weights: thesis}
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
