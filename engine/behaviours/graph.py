"""Mermaid ``stateDiagram-v2`` of a behaviour (``cell graph NAME``), generated from the data.

Included behaviours are drawn as composite states; the behaviour's outcomes are terminal nodes
(``[*]``-bound, styled ``outcome``); edges are labelled with the outcome and, when it needs
autonomy, the level in brackets (``done [full]``). ``current`` highlights the active state.
"""

from __future__ import annotations

from .schema import SUB_BEHAVIOUR, Behaviour


def _id(path: str) -> str:
    return path.replace(".", "__")


def mermaid(tree: Behaviour, current: str | None = None) -> str:
    """The diagram as text (no trailing newline).

    Parameters
    ----------
    tree : Behaviour
        From :func:`~engine.behaviours.format.load_tree`.
    current : str, optional
        Dotted path of the active state, drawn with class ``current``.
    """
    lines = ["stateDiagram-v2", "    classDef outcome fill:#eee,stroke:#555",
             "    classDef current fill:#fd6,stroke:#a60,stroke-width:3px"]
    _body(tree, "", lines, "    ")
    for outcome in tree.outcomes:
        lines.append(f"    {_id('__out__' + outcome)} --> [*]")
    if current:
        lines.append(f"    class {_id(current)} current")
    return "\n".join(lines)


def _body(b: Behaviour, prefix: str, lines: list[str], pad: str) -> None:
    def path(name: str) -> str:
        return f"{prefix}.{name}" if prefix else name

    def out_id(outcome: str) -> str:
        return _id(path("__out__" + outcome))

    lines.append(f"{pad}[*] --> {_id(path(b.initial))}")
    for o in b.outcomes:
        lines.append(f"{pad}state \"{o}\" as {out_id(o)}")
        lines.append(f"{pad}class {out_id(o)} outcome")
    for spec in b.states.values():
        sid = _id(path(spec.name))
        label = spec.name if spec.type != SUB_BEHAVIOUR else f"{spec.name} ({spec.behaviour})"
        if spec.type == SUB_BEHAVIOUR and spec.behaviour in b.subs:
            lines.append(f"{pad}state \"{label}\" as {sid} {{")
            sub = b.subs[spec.behaviour]
            _body(sub, path(spec.name), lines, pad + "    ")
            for o in sub.outcomes:
                lines.append(f"{pad}    {_id(path(spec.name) + '.__out__' + o)} --> [*]")
            lines.append(f"{pad}}}")
        else:
            extra = f" ×{spec.retry_limit}" if spec.retry_limit is not None else ""
            lines.append(f"{pad}state \"{label}: {spec.type}{extra}\" as {sid}")
        for outcome, target in spec.transitions.items():
            dest = out_id(target) if target in b.outcomes else _id(path(target))
            level = spec.autonomy.get(outcome)
            tag = f" [{level}]" if level and level != "off" else ""
            lines.append(f"{pad}{sid} --> {dest}: {outcome}{tag}")
