# What each box of the loop (thesis Fig. 4.1) must expose to take its place: the variables the
# connections of scenarios/systems/loop.yaml use, with causality, type, unit and, where it is
# physical, range. `lidar-esc check-system SYSTEM` checks a system against it, and every run
# refuses a component that does not fulfil its slot. Units are the SI names the FMUs declare
# in their UnitDefinitions; "1" is a dimensionless number (a count, a cost, the LiDAR's
# intensity reading).
#
# Optional variables. What the loop needs to work is required; what only our own boxes use is
# `optional: true`. An absent optional output gives whatever it fed its `default` (held from
# the start); an absent optional input is left unconnected. Each choice, slot by slot:
# - sensor: x is required (the range to the target depends on it); y and heading are optional
#   (a sensor that sees only along x is a sensor; the corridor needs them). R, I, beta, PN and
#   FOV are required: the ESC's cost (thesis Eq. 5.1) and the EI network's features (thesis
#   4.2) are made of them. valid is optional, default true: a sensor without a validity flag
#   always has a return.
# - ei: EI is required (the look-up and the model-guided ESC read it); every input is
#   optional, since which features a classifier reads is its own business.
# - esc: R_ref is required (what the speed controller tracks) and so is J (the cost the ESC
#   minimizes, which every run reports); R is required (the regulated range). The other
#   inputs are optional (an ESC may build its cost from any of them). mode is optional,
#   default 1 (ESC: R_ref comes from the extremum seeking); v_protect optional, default 0
#   (no protection speed); hold_lateral optional, default true (no lateral motion): an ESC
#   without a switching supervisor still regulates.
# - pid: R and R_ref in, v_x out are required: "a speed controller that only tracks R_ref
#   from R is a speed controller". mode, v_protect, hold_lateral and heading are optional
#   inputs (our controller's protection, Experiment II's lateral motion and heading hold);
#   v_y and w_z are optional outputs, default 0 (no lateral motion, no turning).
# - carrier: v_x in and x out are required: "a carrier that moves only along x is a carrier".
#   v_y and w_z are optional inputs; y and heading optional outputs, default 0 (it stays on
#   the line it starts on, facing the target).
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
      x: {causality: input, type: Real, unit: m, description: carrier x position}
      y: {causality: input, type: Real, unit: m, optional: true, description: carrier y position}
      heading: {causality: input, type: Real, unit: rad, optional: true, description: carrier heading}
      R: {causality: output, type: Real, unit: m, min: 0, description: mean range of valid returns}
      I: {causality: output, type: Real, unit: "1", min: 0, description: mean intensity}
      beta: {causality: output, type: Real, unit: m2, min: 0, description: R^2 I (thesis Eq. 2.7)}
      PN: {causality: output, type: Real, unit: "1", min: 0, description: valid returns}
      FOV: {causality: output, type: Real, unit: m2, min: 0, description: thesis Eq. 4.1}
      valid: {causality: output, type: Boolean, optional: true, default: true, description: the scan has a valid return}
  ei:
    description: the Environment Index from the scan features (thesis 4.2)
    variables:
      R: {causality: input, type: Real, unit: m, optional: true, description: mean range}
      I: {causality: input, type: Real, unit: "1", optional: true, description: mean intensity}
      beta: {causality: input, type: Real, unit: m2, optional: true, description: R^2 I}
      PN: {causality: input, type: Real, unit: "1", optional: true, description: valid returns}
      FOV: {causality: input, type: Real, unit: m2, optional: true, description: field of view}
      valid: {causality: input, type: Boolean, optional: true, description: the scan has a valid return}
      EI: {causality: output, type: Integer, min: 0, max: 4, description: "1..4, 0 before any"}
  esc:
    description: cost, switching supervisor and extremum seeking (thesis 4.3)
    variables:
      R: {causality: input, type: Real, unit: m, description: measured range}
      I: {causality: input, type: Real, unit: "1", optional: true, description: mean intensity}
      beta: {causality: input, type: Real, unit: m2, optional: true, description: R^2 I}
      PN: {causality: input, type: Real, unit: "1", optional: true, description: valid returns}
      FOV: {causality: input, type: Real, unit: m2, optional: true, description: field of view}
      valid: {causality: input, type: Boolean, optional: true, description: the scan has a valid return}
      EI: {causality: input, type: Integer, min: 0, max: 4, optional: true, description: Environment Index}
      R_ref: {causality: output, type: Real, unit: m, description: range reference}
      J: {causality: output, type: Real, unit: "1", description: the cost the ESC sees}
      mode: {causality: output, type: Integer, min: 0, max: 2, optional: true, default: 1, description: "0 look-up, 1 ESC, 2 protection"}
      v_protect: {causality: output, type: Real, unit: m/s, optional: true, default: 0.0, description: "protection speed, + toward the target"}
      hold_lateral: {causality: output, type: Boolean, optional: true, default: true, description: Experiment II's lateral motion waits}
  pid:
    description: the speed controller (thesis 4.3.3)
    variables:
      R: {causality: input, type: Real, unit: m, description: measured range}
      R_ref: {causality: input, type: Real, unit: m, description: range reference}
      mode: {causality: input, type: Integer, min: 0, max: 2, optional: true, description: "who sets R_ref: 0 look-up, 1 ESC, 2 protection"}
      v_protect: {causality: input, type: Real, unit: m/s, optional: true, description: protection speed (v_x in mode 2)}
      hold_lateral: {causality: input, type: Boolean, optional: true, description: "true: no lateral motion"}
      heading: {causality: input, type: Real, unit: rad, optional: true, description: "carrier heading, for the heading hold"}
      v_x: {causality: output, type: Real, unit: m/s, description: "x velocity command, + toward the target"}
      v_y: {causality: output, type: Real, unit: m/s, optional: true, default: 0.0, description: y velocity command}
      w_z: {causality: output, type: Real, unit: rad/s, optional: true, default: 0.0, description: angular velocity command}
  carrier:
    description: the mobile platform (thesis 5.1.1)
    variables:
      v_x: {causality: input, type: Real, unit: m/s, description: "body x velocity, + toward the target"}
      v_y: {causality: input, type: Real, unit: m/s, optional: true, description: body y velocity}
      w_z: {causality: input, type: Real, unit: rad/s, optional: true, description: angular velocity}
      x: {causality: output, type: Real, unit: m, description: x position}
      y: {causality: output, type: Real, unit: m, optional: true, default: 0.0, description: y position}
      heading: {causality: output, type: Real, unit: rad, optional: true, default: 0.0, description: heading}
