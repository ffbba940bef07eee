# The closed loop of loop.yaml as five FMI 3.0 FMUs, built with pythonfmu3 from the same
# wrappers (`lidar-esc build-fmus --fmi-version 3`, or `make fmus`). Paths are relative to
# this file.
base: loop.yaml   # its connections, seeds and contracts
components:
  sensor:  {fmu: ../../build/fmus3/LidarSensor.fmu}
  ei:      {fmu: ../../build/fmus3/EIClassifier.fmu}
  esc:     {fmu: ../../build/fmus3/ModelGuidedESC.fmu}
  pid:     {fmu: ../../build/fmus3/SpeedController.fmu}
  carrier: {fmu: ../../build/fmus3/Carrier.fmu}
