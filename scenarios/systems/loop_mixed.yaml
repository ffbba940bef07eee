# The closed loop with FMI 2.0 and FMI 3.0 FMUs mixed: the sensor, ESC and speed controller
# are FMI 3.0 (build/fmus3), the EI classifier and the carrier FMI 2.0 (build/fmus). FMI 2
# Reals connect to FMI 3 Float64s, Integers to Int32s. Paths are relative to this file.
components:
  sensor:  {fmu: ../../build/fmus3/LidarSensor.fmu}
  ei:      {fmu: ../../build/fmus/EIClassifier.fmu}
  esc:     {fmu: ../../build/fmus3/ModelGuidedESC.fmu}
  pid:     {fmu: ../../build/fmus3/SpeedController.fmu}
  carrier: {fmu: ../../build/fmus/Carrier.fmu}
connections:
  - carrier.x -> sensor.x
  - carrier.y -> sensor.y
  - carrier.heading -> sensor.heading
  - sensor.R -> ei.R
  - sensor.I -> ei.I
  - sensor.beta -> ei.beta
  - sensor.PN -> ei.PN
  - sensor.FOV -> ei.FOV
  - sensor.valid -> ei.valid
  - sensor.R -> esc.R
  - sensor.I -> esc.I
  - sensor.beta -> esc.beta
  - sensor.PN -> esc.PN
  - sensor.FOV -> esc.FOV
  - sensor.valid -> esc.valid
  - ei.EI -> esc.EI
  - sensor.R -> pid.R
  - esc.R_ref -> pid.R_ref
  - esc.mode -> pid.mode
  - esc.v_protect -> pid.v_protect
  - esc.hold_lateral -> pid.hold_lateral
  - carrier.heading -> pid.heading
  - pid.v_x -> carrier.v_x
  - pid.v_y -> carrier.v_y
  - pid.w_z -> carrier.w_z
seeds: [sensor.seed]
