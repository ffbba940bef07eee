# The closed loop of thesis Fig. 4.1 with every box run in-process: the wrappers of fmus/ as
# Python classes (python: module:Class), with no FMU and no FMI round trip. The same scenario
# on this system and on loop.yaml gives a byte-identical results.csv.
base: loop.yaml
components:
  sensor:  {python: fmus.lidar_esc_sensor:LidarSensor}
  ei:      {python: fmus.lidar_esc_ei:EIClassifier}
  esc:     {python: fmus.lidar_esc_esc:ModelGuidedESC}
  pid:     {python: fmus.lidar_esc_pid:SpeedController}
  carrier: {python: fmus.lidar_esc_carrier:Carrier}
