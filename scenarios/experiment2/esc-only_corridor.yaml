# Experiment II (thesis 5.3.2): esc-only along a corridor of white wall, a matte
# metal bin, the smooth metal bottom of a door and a wood/white-wall mix. The carrier moves in
# y at 0.05 m/s; the lateral motion pauses while J is abnormal (J > J_abn).
description: experiment II corridor, esc-only, OD 0
system: ../systems/loop.yaml
stop_time: 200.0
step: 0.1
parameters:
  sensor.od: 0.0
  sensor.layout: "10:white_wall:-100:2;9.6:matte_metal:2:3;10:white_wall:3:4;10:smooth_metal:4:5;10:wood_wall_mix:5:100"
  carrier.x0: 7.0
  pid.lateral_speed: 0.05
  esc.method: esc-only
  esc.cost: deployed
  pid.controller: thesis-esc-only
seed: 1
metrics: lidar-esc
