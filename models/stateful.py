"""The contract of every model an FMU wraps: its whole mutable state is its instance.

An FMU's state (fmi2GetFMUstate, fmi2SerializeFMUstate) holds the wrapper's registered
variables and its model object, so a model must keep nothing outside its own attributes: no
module-level caches of run state, no open files, and every random generator on ``self``.

A restored state is input like any other: a model (or a part of it) whose numbers bound the
work of a step defines ``check_state()``, which raises ValueError for a value out of range;
the FMU then refuses the state.

A cache derived from the rest of the state (to skip recomputing it) is named in the class's
``DERIVED``: it is left out of the state, a state that holds it is refused, and the class
gives it a default so that a restored instance rebuilds it.
"""

from __future__ import annotations


class Stateful:
    """Marks a model whose instance is its whole state (see the module docstring)."""
