# Experiment I (thesis 5.3.1): improved on the wooden door at OD 1.3.
description: experiment I, improved, wooden_door, OD 1.3
system: ../systems/loop.yaml
stop_time: 300.0
step: 0.1
parameters:
  sensor.od: 1.3
  sensor.target: wooden_door
  sensor.target_x: 10.0
  carrier.x0: 9.0  # 1.0 m from the target (the thesis gives no start)
  ei.weights: thesis
  esc.method: improved
  esc.cost: deployed
  pid.controller: pid
seed: 1
metrics: lidar-esc
