"""Cycles of a behaviour that no retry limit or loop-safe state guards (Tarjan's SCCs).

A state guards a cycle when it has a ``retry_limit`` or is loop-safe with its arguments
(:meth:`State.loop_safe`: a ``wait`` of a time that is surely > 0, an operator confirmation):
a cycle through zero-time states only would spin without cell time passing.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping

from .schema import Behaviour, StateSpec
from .state import State


def unguarded_cycles(b: Behaviour, registry: Mapping[str, type[State]]) -> list[list[str]]:
    """Cycles of states that pass through no retry-limited or loop-safe state.

    Removes the guarded states and returns one cycle per remaining strongly connected
    component (Tarjan), as a list of state names in file order of their first state.
    """
    def guarded(spec: StateSpec) -> bool:
        cls = registry.get(spec.type)
        return spec.retry_limit is not None or bool(
            cls is not None and cls.loop_safe(spec.args, b.parameters))

    nodes = [n for n, s in b.states.items() if not guarded(s)]
    keep = set(nodes)
    edges = {n: [t for t in b.states[n].transitions.values() if t in keep] for n in nodes}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on: set[str] = set()
    stack: list[str] = []
    out: list[list[str]] = []
    counter = 0
    for root in nodes:
        if root in index:
            continue
        work: list[tuple[str, int]] = [(root, 0)]
        while work:
            v, i = work.pop()
            if i == 0:
                index[v] = low[v] = counter
                counter += 1
                stack.append(v)
                on.add(v)
            if i < len(edges[v]):
                work.append((v, i + 1))
                w = edges[v][i]
                if w not in index:
                    work.append((w, 0))
                elif w in on:
                    low[v] = min(low[v], index[w])
                continue
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop()
                    on.discard(w)
                    comp.append(w)
                    if w == v:
                        break
                if len(comp) > 1 or v in edges[v]:
                    out.append(_cycle_in(comp, edges, nodes))
            if work:
                parent = work[-1][0]
                low[parent] = min(low[parent], low[v])
    return out


def _cycle_in(comp: list[str], edges: Mapping[str, list[str]], order: list[str]) -> list[str]:
    """One cycle through the first (file order) state of a strongly connected component."""
    members = set(comp)
    start = min(comp, key=order.index)
    if start in edges[start]:
        return [start]
    parent: dict[str, str] = {}
    queue: deque[str] = deque()
    for w in edges[start]:
        if w in members and w not in parent:
            parent[w] = start
            queue.append(w)
    while queue and start not in parent:
        v = queue.popleft()
        for w in edges[v]:
            if w in members and w not in parent:
                parent[w] = v
                queue.append(w)
    path: list[str] = []
    v = parent[start]
    while v != start:
        path.append(v)
        v = parent[v]
    return [start, *reversed(path)]
