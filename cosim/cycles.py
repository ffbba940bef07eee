"""The step order of a system's components, and where it cuts each cycle of connections.

Gauss-Seidel (``cosim.algorithms``) steps the components one after another, each reading the
outputs as they are then: a reader after its writer gets the writer's value at t + h, a reader
before it the value at t. Along a cycle of connections some reader must step before its
writer, so the cycle is cut at that connection, which then carries the previous step's value;
where it is cut decides the results. A connection with ``delay: 1`` says where: it always
carries the value its source had when the macro step began (``cosim.wiring`` keeps a copy
where the writer steps first) and is left out of the graph the order follows, as mosaik makes
a cycle's delay explicit on a connection (its ``time_shifted`` connections). A cycle that no
delay cuts is cut before its component listed first (of a cycle that nothing else still
waiting feeds), and ``cut_lines`` says so; that is the one case in which listing the
components in another order changes the results (``CycleWarning``). An explicit ``order:`` of
the system cuts where it says. In Initialization Mode a delayed connection carries its value
like any other (there is no step before t0: the initial values are solved over every
connection, as under Jacobi).

An algebraic loop in FMI's sense is a narrower thing: a cycle along which every component
passes its input on to its output within the same instant (direct feedthrough), which each
FMU declares in its ModelStructure (FMI 2.0 2.2.8, FMI 3.0 2.4.8: an output listed without
``dependencies`` depends on every input, ``dependencies=""`` on none). ``algebraic_loops``
finds those; a cycle without one needs no iteration to be exact, only a place to be cut.
"""

from __future__ import annotations

from dataclasses import dataclass

from cosim.fmitypes import kind

DELAY, ORDER, LISTING, ITSELF = "delay", "order", "listing", "itself"
BY = {DELAY: "delay: 1", ORDER: "the system's order:", LISTING: "listing order",
      ITSELF: "it reads its own output"}
MAX_SHOWN = 4  # connections or cycles named in one line


@dataclass(frozen=True)
class Cut:
    """The connections from ``writer`` to ``reader`` that carry the previous step's value,
    ``by`` what (``BY``), and a cycle they close: the components from the reader to the
    writer (empty if they close none)."""

    writer: str
    reader: str
    connections: tuple
    by: str
    cycle: tuple[str, ...]

    def cycle_text(self) -> str:
        return " -> ".join((*self.cycle, self.reader)) if self.cycle else ""

    def text(self) -> str:
        conns = ", ".join(f"'{c}'" for c in self.connections)
        if self.cycle:
            return f"cycle {self.cycle_text()}: cut at {conns} ({BY[self.by]})"
        return f"on no cycle: {conns}, the previous step's value ({BY[self.by]})"


def _successors(names: list[str], connections, keep=lambda c: True) -> dict[str, list[str]]:
    """Each component's readers over the connections ``keep`` keeps, in listing order."""
    rank = {n: i for i, n in enumerate(names)}
    succ: dict[str, set[str]] = {n: set() for n in names}
    for c in connections:
        if keep(c) and c.src != c.dst and c.src in succ and c.dst in succ:
            succ[c.src].add(c.dst)
    return {n: sorted(s, key=rank.__getitem__) for n, s in succ.items()}


def strongly_connected(nodes: list, succ: dict) -> list[list]:
    """The strongly connected components of the graph (Tarjan 1972, without recursion: a
    system's graph may be deep), each a list of nodes."""
    index: dict = {}
    low: dict = {}
    stack: list = []
    on_stack: set = set()
    found: list[list] = []
    for root in nodes:
        if root in index:
            continue
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        work = [(root, iter(succ[root]))]
        while work:
            v, edges = work[-1]
            for w in edges:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(succ[w])))
                    break
                if w in on_stack:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    parent = work[-1][0]
                    low[parent] = min(low[parent], low[v])
                if low[v] == index[v]:
                    component = []
                    while True:
                        w = stack.pop()
                        on_stack.discard(w)
                        component.append(w)
                        if w == v:
                            break
                    found.append(component)
    return found


def step_order(names: list[str], connections, order: list[str] | None = None) -> list[str]:
    """Gauss-Seidel order: each component after the writers of its connections (Kahn), the
    delayed ones left out; where a cycle leaves none ready, the cycle is cut before its
    component listed first (the first listed of a cycle no other waiting component feeds).
    An explicit ``order`` wins; the components it leaves out follow in listing order."""
    if order:
        return list(order) + [n for n in names if n not in order]
    succ = _successors(names, connections, lambda c: not c.delay)
    deps: dict[str, set[str]] = {n: set() for n in names}
    for n, readers in succ.items():
        for r in readers:
            deps[r].add(n)
    out: list[str] = []
    placed: set[str] = set()
    while len(out) < len(names):
        ready = next((n for n in names if n not in placed and deps[n] <= placed), None)
        if ready is None:
            ready = _first_of_a_source_cycle(names, succ, deps, placed)
        out.append(ready)
        placed.add(ready)
    return out


def _first_of_a_source_cycle(names, succ, deps, placed) -> str:
    """The first listed component of a cycle (strongly connected component) that no other
    waiting component feeds: stepping it first cuts only that cycle's connections into it."""
    rest = [n for n in names if n not in placed]
    waiting = {n: [r for r in succ[n] if r not in placed] for n in rest}
    group = {n: i for i, members in enumerate(strongly_connected(rest, waiting))
             for n in members}
    fed = {group[n] for n in rest if any(group[d] != group[n] for d in deps[n] - placed)}
    return next(n for n in rest if group[n] not in fed)


def cuts(names: list[str], connections, order: list[str], explicit: bool) -> list[Cut]:
    """Where ``order`` (``explicit``: the system's own ``order:``) cuts the connections: each
    delayed connection, and each connection whose reader steps before its writer, grouped by
    (writer, reader), each with the shortest cycle it closes."""
    pos = {n: i for i, n in enumerate(order)}
    groups: dict[tuple[str, str, str], list] = {}
    for c in connections:
        if c.src not in pos or c.dst not in pos:
            continue
        if c.delay:
            by = DELAY
        elif c.src == c.dst:
            by = ITSELF
        elif pos[c.dst] < pos[c.src]:
            by = ORDER if explicit else LISTING
        else:
            continue
        groups.setdefault((c.src, c.dst, by), []).append(c)
    live = _successors(names, connections, lambda c: not c.delay)
    every = _successors(names, connections)
    out = []
    for (writer, reader, by), conns in groups.items():
        cycle = (reader,) if writer == reader else (
            _path(live, reader, writer) or _path(every, reader, writer))
        out.append(Cut(writer, reader, tuple(conns), by, cycle))
    return out


def _path(succ: dict[str, list[str]], start: str, goal: str) -> tuple[str, ...]:
    """A shortest path from ``start`` to ``goal`` (breadth first, in listing order), or ()."""
    before = {start: None}
    frontier = [start]
    while frontier and goal not in before:
        nxt = []
        for n in frontier:
            for r in succ[n]:
                if r not in before:
                    before[r] = n
                    nxt.append(r)
        frontier = nxt
    if goal not in before:
        return ()
    path = [goal]
    while path[-1] != start:
        path.append(before[path[-1]])
    return tuple(reversed(path))


# --- algebraic loops: direct feedthrough (ModelStructure) -------------------------------------
def feedthrough(c) -> dict | None:
    """A component's declared direct dependencies: output name -> the names of the inputs it
    depends on within the same instant (None: every input, as an output ModelStructure lists
    without ``dependencies``); None for a component whose variables are unknown (a python:
    class not imported)."""
    if c.model is None:
        return None

    def ref(v) -> tuple:  # names by value reference: a variables: map renamed the variables
        return v.valueReference, kind(v.type), v.causality

    names = {ref(v): v.name for v in c.model.modelVariables}
    out = {}
    for u in getattr(c.model, "outputs", None) or []:
        name = names.get(ref(u.variable))
        deps = u.dependencies
        out[name] = None if deps is None else {names.get(ref(d)) for d in deps}
    return out


def _feeds(table: dict | None, output: str, input_: str) -> bool:
    """Whether the output depends on the input within the same instant: as declared, and
    where nothing is declared (an output ModelStructure leaves out, a class not imported),
    assumed, as FMI 2.0 2.2.8 says of an absent ``dependencies``."""
    if table is None or output not in table or table[output] is None:
        return True
    return input_ in table[output]


def algebraic_loops(components: dict, connections) -> list[tuple]:
    """The algebraic loops: cycles of connections along which each component's output depends
    directly on the input the cycle enters it by. One cycle (its connections in flow order)
    for each group of connections that form such cycles."""
    conns = list(connections)
    tables = {n: feedthrough(c) for n, c in components.items()}
    by_src: dict[str, list[int]] = {}
    for j, c in enumerate(conns):
        by_src.setdefault(c.src, []).append(j)
    succ = {i: [j for j in by_src.get(c.dst, ())
                if _feeds(tables.get(c.dst), conns[j].src_var, c.dst_var)]
            for i, c in enumerate(conns)}
    loops = []
    for group in strongly_connected(list(succ), succ):
        first, members = min(group), set(group)
        if len(group) == 1 and first not in succ[first]:
            continue
        inside = {i: [j for j in succ[i] if j in members] for i in group}
        back = next(i for i in sorted(group) if first in inside[i])
        path = _path(inside, first, back) if back != first else (first,)
        loops.append(tuple(conns[i] for i in path))
    return loops


def plan(system) -> tuple[list[str], list[Cut]]:
    """A system's step order (``step_order``) and the cuts it makes (``cuts``)."""
    names = list(system.components)
    order = step_order(names, system.connections, system.order)
    return order, cuts(names, system.connections, order, bool(system.order))


def cut_lines(system) -> list[str]:
    """``check-system``'s and ``info``'s lines: the step order, each cut and the algebraic
    loops (none if there is no cycle); nothing for a system without connections."""
    if not system.connections:
        return []
    order, found = plan(system)
    lines = [f"step order: {', '.join(order)}"] + [cut.text() for cut in found]
    hidden = [n for n, c in system.components.items() if c.model is None]
    if any(cut.cycle for cut in found):
        lines.append(f"algebraic loops: not checked ({', '.join(hidden)}: not imported)"
                     if hidden else loop_line(algebraic_loops(system.components,
                                                              system.connections)))
    return lines


def loop_line(loops: list[tuple]) -> str:
    if not loops:
        return ("algebraic loops: none (on every cycle some output depends on no input within "
                "the step, as its FMU's ModelStructure declares)")
    shown = "; ".join(" -> ".join(f"'{c}'" for c in loop) for loop in loops[:MAX_SHOWN])
    more = f" (and {len(loops) - MAX_SHOWN} more)" if len(loops) > MAX_SHOWN else ""
    return (f"algebraic loops (each output on one depends directly on the input before it, "
            f"as its ModelStructure declares or, declaring nothing, implies): {shown}{more}; "
            "each is cut as above, one step late, without iteration")


def listing_warning(system) -> str | None:
    """The warning line for cycles cut only by listing order, or None: which cycles, where
    each is cut, and the fix that keeps the results (``delay: 1`` on those connections)."""
    found = [c for c in plan(system)[1] if c.by == LISTING]
    if not found:
        return None
    conns = [c for cut in found for c in cut.connections]
    where = "; ".join(f"{cut.cycle_text()} at {_listed(cut.connections)}"
                      for cut in found[:MAX_SHOWN])
    more = f" (and {len(found) - MAX_SHOWN} more)" if len(found) > MAX_SHOWN else ""
    return (f"{system.path}: {len(found)} connection cycle(s) cut by listing order, so listing "
            f"the components in another order changes the results: {where}{more}; to keep "
            f"these results say so with delay: 1 on {'it' if len(conns) == 1 else 'each'} "
            f"(- '{conns[0]}': {{delay: 1}})")


def _listed(connections: tuple) -> str:
    shown = ", ".join(f"'{c}'" for c in connections[:MAX_SHOWN])
    return shown + (f" (and {len(connections) - MAX_SHOWN} more)"
                    if len(connections) > MAX_SHOWN else "")
