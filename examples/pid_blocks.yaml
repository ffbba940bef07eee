# The pid slot filled by a subsystem of two plain blocks (examples/blocks.py): a Feedback
# forms the range error e = R - R_ref, a PI turns it into the x velocity. Its connectors give
# the blocks' unit-less ends the slot's units. Such a box has none of our protection inputs
# (mode, v_protect: optional in the contract), so nothing brings the carrier back once the
# sensor loses the target; k = 0.05 m/s per m (no integral to speak of: Ti = 10^6 s) is slow
# enough that the ESC's excursion after an OD step stays within the sensor's range (issue 33's
# gain sweep: k 0.05 and 0.075 regulate through all four ODs of scenarios/default.yaml for
# seeds 1 to 5, 0.1 to 0.15 lose the target for some). Run it with
#   lidar-esc run scenarios/default.yaml --swap pid=examples/pid_blocks.yaml
description: a comparison block and a PI controller of another tool's kind
inputs: {R: m, R_ref: m}
outputs: {v_x: m/s}
components:
  err: {python: blocks.py:Feedback}
  ctrl: {python: blocks.py:PI, parameters: {k: 0.05, Ti: 1.0e6}}
connections:
  - R -> err.u1
  - R_ref -> err.u2
  - err.y -> ctrl.u
  - ctrl.y -> v_x
