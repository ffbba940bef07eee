"""``make reproduce``: thesis chapter 5 in co-simulation, next to the thesis's numbers."""
