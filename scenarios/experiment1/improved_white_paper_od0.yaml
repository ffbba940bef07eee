# Experiment I (thesis 5.3.1): improved on the white paper at OD 0.
description: experiment I, improved, white_paper, OD 0
system: ../systems/loop.yaml
stop_time: 300.0
step: 0.1
parameters:
  sensor.od: 0.0
  sensor.target: white_paper
  sensor.target_x: 10.0
  carrier.x0: 9.0  # 1.0 m from the target (the thesis gives no start)
  ei.weights: thesis
  esc.method: improved
  esc.cost: deployed
  pid.controller: pid
seed: 1
metrics: lidar-esc
