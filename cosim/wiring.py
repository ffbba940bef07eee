"""The execution's data plane: every exchanged value lives in one flat list, ``store``.

Built once per run from the connections and the recorded variables. Each component reads its
needed variables into a contiguous slice of the store (``ValueBlock.get_into``) and sets its
inputs from a fixed list of store indices, so a macro step does no name lookups, no dict
building and no ctypes allocation.
"""

from __future__ import annotations

import math
from operator import itemgetter

from cosim import transforms
from cosim.fmitypes import kind
from cosim.interface import Component, ValueBlock


def _picker(indices: list[int]):
    """A function returning store[i] for the indices, always as a tuple."""
    if not indices:
        return lambda store: ()
    if len(indices) == 1:
        i = indices[0]
        return lambda store: (store[i],)
    return itemgetter(*indices)


def _transformed(pick, functions: list):
    """``pick`` with each value passed through its connection's function (None: as it is);
    ``pick`` itself where no connection transforms (the loop's connections cost nothing)."""
    if not any(functions):
        return pick
    steps = list(enumerate(functions))

    def picked(store):
        values = list(pick(store))
        for i, f in steps:
            if f is not None:
                values[i] = f(values[i])
        return values

    return picked


class Wiring:
    def __init__(self, scenario, comps: dict[str, Component], order: list[str]) -> None:
        from cosim.names import source_of

        system = scenario.system
        needed: dict[str, set[str]] = {n: set() for n in comps}
        for c in system.connections:
            needed[c.src].add(c.src_var)
        # A recorded name shows a real variable (a connector's inner end), or a default.
        shown = [source_of(system, *ref) for ref in scenario.record]
        for src in shown:
            if src is not None:
                needed[src[0]].add(src[1])
        self.readers: dict[str, ValueBlock] = {}
        self.base: dict[str, int] = {}
        self.slot: dict[tuple[str, str], int] = {}
        size = 0
        for name in order:
            block = comps[name].block(sorted(needed[name]))
            self.readers[name], self.base[name] = block, size
            for i, var in enumerate(block.names):
                self.slot[(name, var)] = size + i
            size += block.size
        # Absent optional outputs that are recorded: their defaults, after every block.
        constants = [system.defaults[ref] for ref, src in zip(scenario.record, shown,
                                                              strict=True) if src is None]
        self.store: list = [0.0] * size + constants
        # A delayed connection (delay: 1) reads its source as it was when the macro step
        # began. Where the reader steps first the store still holds that value; where the
        # writer steps first the reader reads a copy taken then (``latch``), after the
        # constants. The copies follow the live values in Initialization Mode (no step yet).
        pos = {n: i for i, n in enumerate(order)}
        copies: dict[int, int] = {}  # source's index -> its copy's
        for c in system.connections:
            if c.delay and pos[c.src] < pos[c.dst]:
                copies.setdefault(self.slot[(c.src, c.src_var)], len(self.store) + len(copies))
        self.store += [0.0] * len(copies)
        self.latched = [(copy, src) for src, copy in copies.items()]
        # Values read but published later (slow components, Jacobi), and whose they are.
        self.buffers = {n: [0.0] * b.size for n, b in self.readers.items()}
        self.pending: set[str] = set()
        self.writers: dict[str, tuple[ValueBlock, object]] = {}
        for name in order:
            links = {c.dst_var: (self._source(c, pos, copies), transforms.function(system, c))
                     for c in system.connections if c.dst == name}
            block = comps[name].block(list(links))
            pick = _picker([links[v][0] for v in block.names])
            self.writers[name] = (block, _transformed(pick, [links[v][1] for v in block.names]))
        fixed = iter(range(size, size + len(constants)))
        self.record = _picker([self.slot[src] if src is not None else next(fixed)
                               for src in shown])
        # What initialization reads: only the outputs a connection carries (FMPy and fmusim
        # read nothing else before exitInitializationMode; some FMUs count such reads).
        self.sources: dict[str, tuple[ValueBlock, list[int], list]] = {}
        for name in order:
            fed = sorted({c.src_var for c in scenario.system.connections if c.src == name})
            if fed:
                block = comps[name].block(fed)
                self.sources[name] = (block, [self.slot[(name, v)] for v in block.names],
                                      [0.0] * block.size)
        # Each block's slices of Real values, checked for NaN and infinity after every read.
        self.reals = {n: [(a, b) for typ, a, b in block.groups if kind(typ) == "Real"]
                      for n, block in self.readers.items()}

    def _source(self, c, pos: dict[str, int], copies: dict[int, int]) -> int:
        """The store index a connection's reader reads: its source, or the source's copy."""
        src = self.slot[(c.src, c.src_var)]
        return copies[src] if c.delay and pos[c.src] < pos[c.dst] else src

    def latch(self) -> None:
        """Copy the delayed connections' sources, as they are when a macro step begins."""
        store = self.store
        for copy, src in self.latched:
            store[copy] = store[src]

    def bind(self) -> None:
        for block in self.readers.values():
            block.bind()
        for block, _, _ in self.sources.values():
            block.bind()
        for block, _ in self.writers.values():
            block.bind()

    def forget_inputs(self) -> None:
        """After an event set variables directly, set every input again at the next step."""
        for block, _ in self.writers.values():
            block.forget()

    def set_inputs(self, name: str, source: list) -> bool:
        """Set the component's connected inputs; False if none changed (no call made)."""
        block, pick = self.writers[name]
        return bool(block.size) and block.set_values(pick(source))

    def read(self, name: str, publish_now: bool) -> str | None:
        """Read the component's values; returns the name of a non-finite Real output, if any."""
        block = self.readers[name]
        if publish_now:
            target, offset = self.store, self.base[name]
        else:
            target, offset = self.buffers[name], 0
            self.pending.add(name)
        block.get_into(target, offset)
        for a, b in self.reals[name]:
            if not math.isfinite(sum(target[offset + a: offset + b])):
                return self.non_finite(name, target, offset)
        return None

    def stepper(self, name: str, publish_now: bool) -> tuple:
        """What the time loop calls for the component, bound once: (set_values or None, the
        pick of its inputs from the store, get_into, where its values go and from which
        index, the absolute (start, stop) of each Real slice there, whether they wait to be
        published). ``set_inputs`` and ``read`` do the same, looked up on each call."""
        block, pick = self.writers[name]
        reader = self.readers[name]
        target, offset = (self.store, self.base[name]) if publish_now else \
            (self.buffers[name], 0)
        reals = [(offset + a, offset + b) for a, b in self.reals[name]]
        return (block.set_values if block.size else None, pick, reader.get_into, target,
                offset, reals, not publish_now)

    def non_finite(self, name: str, target: list, offset: int) -> str | None:
        """The name of the component's non-finite Real output in ``target``, if any."""
        block = self.readers[name]
        for a, b in self.reals[name]:
            for i in range(a, b):
                if not math.isfinite(target[offset + i]):
                    return f"output {block.names[i]} is {target[offset + i]}"
        return None

    def read_sources(self, name: str) -> str | None:
        """Read the component's connected outputs only (in Initialization Mode); returns the
        name of a non-finite Real among them, if any."""
        if name not in self.sources:
            return None
        block, slots, buffer = self.sources[name]
        block.get_into(buffer, 0)
        for i, slot in enumerate(slots):
            self.store[slot] = buffer[i]
        self.latch()
        for typ, a, b in block.groups:
            if kind(typ) == "Real":
                for i in range(a, b):
                    if not math.isfinite(buffer[i]):
                        return f"output {block.names[i]} is {buffer[i]}"
        return None

    def publish(self, name: str) -> None:
        self.pending.discard(name)
        base, values = self.base[name], self.buffers[name]
        self.store[base: base + len(values)] = values

    # --- the named view, for checkpoints and events ------------------------------------------
    def outputs(self) -> dict[str, dict[str, object]]:
        return {n: dict(zip(b.names, self.store[self.base[n]: self.base[n] + b.size],
                            strict=True)) for n, b in self.readers.items()}

    def kinds(self) -> dict[str, dict[str, str]]:
        """Each read variable's FMI type, by instance."""
        return {n: {b.names[i]: typ for typ, a, z in b.groups for i in range(a, z)}
                for n, b in self.readers.items()}

    def pending_named(self) -> dict[str, dict[str, object]]:
        return {n: dict(zip(self.readers[n].names, self.buffers[n], strict=True))
                for n in self.pending}

    def load(self, outputs: dict, pending: dict) -> None:
        for n, values in outputs.items():
            for var, value in values.items():
                self.store[self.slot[(n, var)]] = value
        for n, values in pending.items():
            self.buffers[n][:] = [values[v] for v in self.readers[n].names]
        self.pending = set(pending)
