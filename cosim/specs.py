"""What a loaded system is, as data: its components (``ComponentSpec``), its connections
(``Connection``) and the system itself (``SystemSpec``), made by ``cosim.system.load_system``
(or an SSP's reader, ``cosim.ssp``) and read by everything after it."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from cosim.errors import ConfigError, brief, suggest
from cosim.fmitypes import unsupported
from cosim.interface import Kind


@dataclass(frozen=True)
class Connection:
    src: str
    src_var: str
    dst: str
    dst_var: str
    transform: object = None  # cosim.transforms.Transform: a factor, units, a mapping
    delay: int = 0  # 1: the reader gets the value of the previous step (cosim.cycles)

    def __str__(self) -> str:
        return f"{end_name(self.src, self.src_var)} -> {end_name(self.dst, self.dst_var)}"


def end_name(inst: str, var: str) -> str:
    """'sensor.R', or 'R' for a connector of the subsystem itself (instance '')."""
    return f"{inst}.{var}" if inst else var


@dataclass
class ComponentSpec:
    name: str
    fmu: Path | None  # None for a python: component
    parameters: dict = field(default_factory=dict)
    model: object = None  # fmpy ModelDescription, read during validation
    python: str | None = None  # 'module:Class' or 'file.py:Class'
    python_class: type | None = None
    source: Path | None = None  # the file that holds its code: the FMU, or the module's file
    slot: str | None = None
    origin: str | None = None  # where the FMU came from, if not ``fmu`` (an SSP's member)
    variables: dict = field(default_factory=dict)  # a map: slot's name -> the FMU's own name
    # What kind of box it is (cosim.component.FMU, cosim.python_component.PYTHON): everything
    # that differs between kinds, from its label to the factory of its instances.
    kind: Kind | None = None

    def __post_init__(self) -> None:
        if self.kind is None:
            raise TypeError(f"component {self.name}: a ComponentSpec needs its kind")

    @property
    def fmi(self) -> int:
        return 3 if str(getattr(self.model, "fmiVersion", "2")).startswith("3") else 2

    @property
    def imported(self) -> bool:
        """False for a python: component located but not imported (``import_python=False``):
        its variables are unknown, so nothing about them can be checked."""
        return self.model is not None

    @property
    def label(self) -> str:
        """How messages name what runs it: the FMU's file name or 'python:module:Class'."""
        return self.kind.label(self)

    def fmi_of(self, var: str) -> int:
        return self.fmi

    def own_name(self, var: str) -> str:
        """The FMU's (or class's) own name of a variable the map renamed, else ``var``."""
        return self.variables.get(var, var)

    def slot_name(self, own: str) -> str:
        """The slot's name of the FMU's own variable ``own`` (the map's), else ``own``."""
        return next((name for name, o in self.variables.items() if o == own), own)

    def variable(self, var: str, where: str):
        variables = {v.name: v for v in self.model.modelVariables}
        if var not in variables:
            raise ConfigError(f"{where}: {self.name} ({self.label}) has no variable {brief(var)}"
                              + suggest(var, variables, "variables"))
        why = unsupported(variables[var])
        if why:
            raise ConfigError(f"{where}: {self.name}.{var} ({self.label}) is {why}, which "
                              "the master does not exchange")
        return variables[var]


@dataclass
class SystemSpec:
    path: Path
    components: dict[str, ComponentSpec]
    connections: list[Connection]
    seeds: list[tuple[str, str]]
    order: list[str] | None = None
    contracts: dict | None = None  # slot name -> cosim.contracts.Slot
    warnings: list[str] = field(default_factory=list)  # one line each, for the user
    # What the master did that the user should know of (cosim.errors.Note): a value dropped
    # (SystemNote), a unit converted (cosim.transforms.UnitNote); one line each.
    notes: list[str] = field(default_factory=list)
    # The slot-level view (cosim.assembly): the top-level instances (components and
    # subsystems) and the connections between them as written, for contracts and exports.
    members: dict = field(default_factory=dict)
    links: list[Connection] = field(default_factory=list)
    subsystems: dict = field(default_factory=dict)  # flattened name -> cosim.subsystem.Subsystem
    # (subsystem, connector) -> the real (component, variable) ends it stands for
    aliases: dict[tuple[str, str], tuple[tuple[str, str], ...]] = field(default_factory=dict)
    # (instance, absent optional output) -> its slot's default; and the inputs it holds
    defaults: dict[tuple[str, str], object] = field(default_factory=dict)
    held: dict[tuple[str, str], object] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.members:  # a flat system: its components are its instances
            self.members = dict(self.components)
            self.links = list(self.connections)
    unchecked: list[str] = field(default_factory=list)  # what a component not imported hides


def component(system: SystemSpec, name: str, where: str) -> ComponentSpec:
    if name not in system.components:
        raise ConfigError(f"{where}: unknown component {brief(name)}"
                          + suggest(name, system.components, "components"))
    return system.components[name]


def slot_of(system: SystemSpec, c: ComponentSpec) -> str | None:
    """The slot a component fills: its own ``slot:``, else the slot of its name, if any."""
    if c.slot is not None:
        return c.slot
    return c.name if system.contracts and c.name in system.contracts else None
