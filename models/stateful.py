"""Explicit, copyable model state: what an FMU's get/set FMU state needs."""

from __future__ import annotations

import copy


class Stateful:
    """A model whose whole mutable state is its instance dictionary.

    ``get_state`` returns a deep copy, so a saved state never aliases the live model.
    """

    def get_state(self) -> dict:
        return copy.deepcopy(self.__dict__)

    def set_state(self, state: dict) -> None:
        self.__dict__.update(copy.deepcopy(state))
