"""Watch and steer a running co-simulation from a local web page (``cosim.live.serve``).

The parts, each knowing nothing of the system it shows:
- ``catalog``: what the page offers, read from the model descriptions: the plots (the recorded
  outputs, grouped by unit) and a control for every tunable parameter and unconnected input,
  with its type, unit and declared range;
- ``control``: the run's side: an observer that paces the run against the wall clock (x1,
  x10, as fast as it can), pauses it, single-steps it and stops it, and a manipulator that
  applies the page's checked changes before the next step, as timed events;
- ``session``: those events written to the run folder as a scenario that replays the run;
- ``views``: application plug-ins (entry point group ``cosim.live``) that lay out the plots,
  feature some controls and draw a top view of the scene;
- ``server``: the aiohttp server of the page and its websocket, on loopback with a token.
"""
