# The default scenario (`make run`): model-guided ESC as the robot ran it, with its own EI
# network, on the wooden door, while the ND filter steps OD 0 -> 0.6 -> 1.3 -> 1.9. The robot's
# code looks the EI up once and then ignores it: at each new environment its ESC alone (its
# dither reset on J > J_abn) re-converges. `--set esc.method=algorithm1` runs the thesis text's
# switching, which re-initializes through the look-up at each EI change.
description: model-guided ESC (thesis-deployed) through four ODs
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
  esc.method: thesis-deployed
  esc.cost: deployed
  pid.controller: thesis-deployed
events:
  - {t: 60, set: {sensor.od: 0.6}}
  - {t: 120, set: {sensor.od: 1.3}}
  - {t: 180, set: {sensor.od: 1.9}}
seed: 1
metrics: lidar-esc
