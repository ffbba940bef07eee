# Environment change: the ND filter steps OD 0 -> 1.3 -> 1.9 mid-run (improved).
description: environment change, improved, OD 0 -> 1.3 -> 1.9
system: ../systems/loop.yaml
stop_time: 180.0
step: 0.1
parameters:
  sensor.od: 0.0
  sensor.target: wooden_door
  carrier.x0: 7.5
  ei.weights: thesis
  esc.method: improved
  esc.cost: deployed
  pid.controller: pid
events:
  - {t: 60, set: {sensor.od: 1.3}}
  - {t: 120, set: {sensor.od: 1.9}}
seed: 1
metrics: lidar-esc
