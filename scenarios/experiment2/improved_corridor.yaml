# Experiment II (thesis 5.3.2): improved along a corridor of white wall, a matte
# metal bin, the smooth metal bottom of a door and a wood/white-wall mix. As on the robot, the
# carrier moves in y at 0.15 m/s once 3 cost messages in a row are below 30 in ESC
# mode, and stops after 3 above 40, in protection and on reaching its look-up range.
description: experiment II corridor, improved, OD 0
system: ../systems/loop.yaml
stop_time: 150.0
step: 0.1
parameters:
  sensor.od: 0.0
  sensor.layout: "10:white_wall:-100:6.4;9.6:matte_metal:6.4:6.9;10:white_wall:6.9:8;10:smooth_metal:8:8.9;10:wood_wall_mix:8.9:100"
  carrier.x0: 7.0
  pid.lateral_speed: 0.15
  ei.weights: thesis
  esc.method: improved
  esc.cost: deployed
  pid.controller: pid
seed: 1
metrics: lidar-esc
