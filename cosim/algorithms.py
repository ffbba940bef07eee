"""Co-simulation algorithms: in which order components step, and what their inputs read.

As in libcosim, the algorithm is its own object: the execution owns the time loop and asks the
algorithm three things per macro step (t_k to t_k + h):

* ``order(default)``: the step order (``default`` is the dependency order of the system);
* ``inputs(store)``: the values inputs are set from while the step runs;
* ``publishes_at_once(m)``: whether a component stepping over m macro steps makes its new
  outputs visible to the components after it in the same macro step.

A component with its own step m h always publishes at t_k + m h. Add an algorithm by
subclassing ``Algorithm`` and calling ``register``; ``run_scenario``, ``simulate`` and sweep
files then accept its name (a sweep's workers must import the module that registers it).
"""

from __future__ import annotations


class Algorithm:
    """The interface; subclasses set ``name`` and override what they change."""

    name = ""

    def order(self, default: list[str]) -> list[str]:
        return list(default)

    def inputs(self, store: list) -> list:
        """Inputs read the live outputs (Gauss-Seidel) unless a subclass snapshots them."""
        return store

    def publishes_at_once(self, m: int) -> bool:
        return m == 1


class GaussSeidel(Algorithm):
    """Components step one after the other; each reads the outputs as they are now, so those
    earlier in the order are already at t_k + h."""

    name = "gauss-seidel"


class Jacobi(Algorithm):
    """Every component reads the outputs at t_k, then all step."""

    name = "jacobi"

    def inputs(self, store: list) -> list:
        return list(store)

    def publishes_at_once(self, m: int) -> bool:
        return False


ALGORITHMS: dict[str, type[Algorithm]] = {}


def register(cls: type[Algorithm]) -> type[Algorithm]:
    """Make an algorithm available by its name (usable as a class decorator)."""
    if not cls.name:
        raise ValueError(f"{cls.__name__} has no name")
    ALGORITHMS[cls.name] = cls
    return cls


for _cls in (GaussSeidel, Jacobi):
    register(_cls)


def algorithm(name_or_instance: str | Algorithm) -> Algorithm:
    """An algorithm instance from a registered name (or the instance itself)."""
    if isinstance(name_or_instance, Algorithm):
        return name_or_instance
    try:
        return ALGORITHMS[name_or_instance]()
    except KeyError:
        raise ValueError(f"unknown algorithm {name_or_instance!r}; valid: "
                         f"{', '.join(ALGORITHMS)}") from None
