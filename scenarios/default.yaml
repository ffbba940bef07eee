# The default scenario (`make run`): model-guided ESC with the thesis text's switching
# (Algorithm 1: an EI change re-initializes through the look-up) and the robot's own EI network,
# on the wooden door, while the ND filter steps OD 0 -> 0.6 -> 1.3 -> 1.9. One run shows the EI
# switching and the ESC re-converging at each environment. The robot's deployed code
# (esc.method: thesis-deployed) ignores EI once its ESC runs.
description: model-guided ESC (algorithm1) through four ODs
system: systems/loop.yaml
start_time: 0.0
stop_time: 240.0
step: 0.1
parameters:
  sensor.od: 0.0
  sensor.target: wooden_door
  sensor.target_x: 10.0
  carrier.x0: 7.5           # 2.5 m from the target
  ei.weights: thesis
  esc.method: algorithm1
  esc.cost: deployed
  pid.controller: thesis-deployed
events:
  - {t: 60, set: {sensor.od: 0.6}}
  - {t: 120, set: {sensor.od: 1.3}}
  - {t: 180, set: {sensor.od: 1.9}}
seed: 1
metrics: lidar-esc
