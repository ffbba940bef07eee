# What each box of the loop (thesis Fig. 4.1) must expose to take its place: the variables the
# connections of scenarios/systems/loop.yaml use, with causality, type, unit and, where it is
# physical, range. `lidar-esc check-system SYSTEM` checks a system against it, and every run
# refuses a component that does not fulfil its slot. Units are the SI names the FMUs declare
# in their UnitDefinitions; "1" is a dimensionless number (a count, a cost, the LiDAR's
# intensity reading).
description: the LiDAR detection-range regulation loop of lidar-esc
units:
  "1": {}
  m: {m: 1}
  m2: {m: 2}
  rad: {rad: 1}
  m/s: {m: 1, s: -1}
  rad/s: {rad: 1, s: -1}
slots:
  sensor:
    description: a LiDAR scan's features from the carrier pose and the environment
    variables:
      x: {causality: input, type: Real, unit: m}
      y: {causality: input, type: Real, unit: m}
      heading: {causality: input, type: Real, unit: rad}
      R: {causality: output, type: Real, unit: m, min: 0, description: mean range of valid returns}
      I: {causality: output, type: Real, unit: "1", min: 0, description: mean intensity}
      beta: {causality: output, type: Real, unit: m2, min: 0, description: R^2 I (thesis Eq. 2.7)}
      PN: {causality: output, type: Real, unit: "1", min: 0, description: valid returns}
      FOV: {causality: output, type: Real, unit: m2, min: 0, description: thesis Eq. 4.1}
      valid: {causality: output, type: Boolean, description: the scan has a valid return}
  ei:
    description: the Environment Index from the scan features (thesis 4.2)
    variables:
      R: {causality: input, type: Real, unit: m}
      I: {causality: input, type: Real, unit: "1"}
      beta: {causality: input, type: Real, unit: m2}
      PN: {causality: input, type: Real, unit: "1"}
      FOV: {causality: input, type: Real, unit: m2}
      valid: {causality: input, type: Boolean}
      EI: {causality: output, type: Integer, min: 0, max: 4, description: "1..4, 0 before any"}
  esc:
    description: cost, switching supervisor and extremum seeking (thesis 4.3)
    variables:
      R: {causality: input, type: Real, unit: m}
      I: {causality: input, type: Real, unit: "1"}
      beta: {causality: input, type: Real, unit: m2}
      PN: {causality: input, type: Real, unit: "1"}
      FOV: {causality: input, type: Real, unit: m2}
      valid: {causality: input, type: Boolean}
      EI: {causality: input, type: Integer, min: 0, max: 4}
      R_ref: {causality: output, type: Real, unit: m, description: range reference}
      J: {causality: output, type: Real, unit: "1", description: the cost the ESC sees}
      mode: {causality: output, type: Integer, min: 0, max: 2, description: "0 look-up, 1 ESC, 2 protection"}
      v_protect: {causality: output, type: Real, unit: m/s, description: "protection speed, + toward the target"}
      hold_lateral: {causality: output, type: Boolean, description: Experiment II's lateral motion waits}
  pid:
    description: the speed controller (thesis 4.3.3)
    variables:
      R: {causality: input, type: Real, unit: m}
      R_ref: {causality: input, type: Real, unit: m}
      mode: {causality: input, type: Integer, min: 0, max: 2}
      v_protect: {causality: input, type: Real, unit: m/s}
      hold_lateral: {causality: input, type: Boolean}
      heading: {causality: input, type: Real, unit: rad}
      v_x: {causality: output, type: Real, unit: m/s}
      v_y: {causality: output, type: Real, unit: m/s}
      w_z: {causality: output, type: Real, unit: rad/s}
  carrier:
    description: the mobile platform (thesis 5.1.1)
    variables:
      v_x: {causality: input, type: Real, unit: m/s, description: "body x velocity, + toward the target"}
      v_y: {causality: input, type: Real, unit: m/s}
      w_z: {causality: input, type: Real, unit: rad/s}
      x: {causality: output, type: Real, unit: m}
      y: {causality: output, type: Real, unit: m}
      heading: {causality: output, type: Real, unit: rad}
