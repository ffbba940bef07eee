# The default scenario's OD steps (0 -> 0.6 -> 1.3 -> 1.9) with a user's own ESC in the loop
# (examples/my_esc.py, in-process). It sets no esc parameter of ours: MyESC has its own.
description: a user's own perturbation ESC (examples/my_esc.py) through four ODs
system: loop_my_esc.yaml
stop_time: 240.0
step: 0.1
parameters:
  sensor.target: wooden_door
  carrier.x0: 7.5           # 2.5 m from the target
  pid.controller: thesis-deployed
events:
  - {t: 60, set: {sensor.od: 0.6}}
  - {t: 120, set: {sensor.od: 1.3}}
  - {t: 180, set: {sensor.od: 1.9}}
seed: 1
metrics: lidar-esc
