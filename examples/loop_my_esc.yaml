# The loop of scenarios/systems/loop.yaml with examples/my_esc.py in the esc slot: one line.
base: ../scenarios/systems/loop.yaml
components:
  esc: {python: my_esc.py:MyESC}
