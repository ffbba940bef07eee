# The closed loop of five FMUs (thesis Fig. 4.1). FMU paths are relative to this file;
# build them with `make fmus`. Each box is the slot of its name in ../contracts/loop.yaml.
contracts: ../contracts/loop.yaml
components:
  sensor:  {fmu: ../../build/fmus/LidarSensor.fmu}
  ei:      {fmu: ../../build/fmus/EIClassifier.fmu}
  esc:     {fmu: ../../build/fmus/ModelGuidedESC.fmu}
  pid:     {fmu: ../../build/fmus/SpeedController.fmu}
  carrier: {fmu: ../../build/fmus/Carrier.fmu}
# The carrier's pose is its state: the sensor scans from, and the speed controller holds the
# heading of, the pose the step starts at. So those connections carry the previous step's
# value (delay: 1), and that is where the loop's two cycles are cut (`lidar-esc check-system`
# names them): listing the components in another order changes nothing.
connections:
  - 'carrier.x -> sensor.x': {delay: 1}
  - 'carrier.y -> sensor.y': {delay: 1}
  - 'carrier.heading -> sensor.heading': {delay: 1}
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
  - 'carrier.heading -> pid.heading': {delay: 1}
  - pid.v_x -> carrier.v_x
  - pid.v_y -> carrier.v_y
  - pid.w_z -> carrier.w_z
seeds: [sensor.seed]
