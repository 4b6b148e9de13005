"""The ``cell`` command groups, one module each, and the group that loads them when used.

A command module imports what its commands need (the engine, the composition root and through
it the simulation, the solvers, plotting); ``cell --help`` and ``cell skills ls`` must not pay
for modules they do not use. :class:`LazyGroup` (the pattern of click's documentation,
"Lazily Loading Subcommands") knows each command by name, its one-line help and a function
that imports and returns it; the module is imported only when the command is looked up to be
run or to print its own help. Commands are loaded by calling functions, not by resolving
strings: a table entry is checked by mypy and by the tests like any other import.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import click


@dataclass(frozen=True)
class LazyCommand:
    """A command of a :class:`LazyGroup` that is imported on first use.

    Attributes
    ----------
    summary : str
        The first paragraph of the command's help (``cell --help`` shortens it to its line,
        as click does with the docstring). A test checks it against the loaded command.
    load : callable
        ``load() -> click.Command``: imports the command's module and returns the command.
        Called at most once per group.
    """

    summary: str
    load: Callable[[], click.Command]


class LazyGroup(click.Group):
    """A click group whose commands are imported when they are looked up.

    Parameters
    ----------
    lazy : mapping of str to LazyCommand
        Command name -> its summary and loader. Commands added with ``add_command`` work as in
        a plain group.
    **kwargs
        Passed to :class:`click.Group`.
    """

    def __init__(self, *args: Any, lazy: Mapping[str, LazyCommand] | None = None,
                 **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.lazy: dict[str, LazyCommand] = dict(lazy or {})

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted({*super().list_commands(ctx), *self.lazy})

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        if cmd_name not in self.commands and cmd_name in self.lazy:
            self.add_command(self.lazy[cmd_name].load(), cmd_name)
        return super().get_command(ctx, cmd_name)

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        """The "Commands" section of the help, from the summaries of commands not yet loaded
        (the same text click makes of their docstrings) without importing them."""
        names = self.list_commands(ctx)
        if not names:
            return
        limit = formatter.width - 6 - max(len(n) for n in names)
        rows = []
        for name in names:
            loaded = self.commands.get(name)
            if loaded is not None:
                if not loaded.hidden:
                    rows.append((name, loaded.get_short_help_str(limit)))
            else:
                # A stand-in with the same help: click shortens it as it would the command's.
                stand_in = click.Command(name, help=self.lazy[name].summary)
                rows.append((name, stand_in.get_short_help_str(limit)))
        if rows:
            with formatter.section("Commands"):
                formatter.write_dl(rows)


__all__ = ["LazyCommand", "LazyGroup"]
