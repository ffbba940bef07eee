# Experiment I (thesis 5.3.1): thesis-0.5s on the wooden door at OD 1.3.
description: experiment I, thesis-0.5s, wooden_door, OD 1.3
system: ../systems/loop.yaml
stop_time: 300.0
step: 0.1
parameters:
  sensor.od: 1.3
  sensor.target: wooden_door
  sensor.target_x: 10.0
  carrier.x0: 9.0  # 1.0 m from the target (the thesis gives no start)
  ei.weights: thesis
  esc.method: thesis-0.5s
  esc.cost: deployed
  pid.controller: thesis-deployed
seed: 1
metrics: lidar-esc
