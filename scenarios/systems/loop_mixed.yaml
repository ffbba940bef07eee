# The closed loop with FMI 2.0 and FMI 3.0 FMUs mixed: the sensor, ESC and speed controller
# are FMI 3.0 (build/fmus3), the EI classifier and the carrier FMI 2.0 (build/fmus). FMI 2
# Reals connect to FMI 3 Float64s, Integers to Int32s. Paths are relative to this file.
base: loop.yaml   # its connections, seeds and contracts
components:
  sensor:  {fmu: ../../build/fmus3/LidarSensor.fmu}
  ei:      {fmu: ../../build/fmus/EIClassifier.fmu}
  esc:     {fmu: ../../build/fmus3/ModelGuidedESC.fmu}
  pid:     {fmu: ../../build/fmus3/SpeedController.fmu}
  carrier: {fmu: ../../build/fmus/Carrier.fmu}
