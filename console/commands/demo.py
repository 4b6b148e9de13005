"""``cell demo``: a short, teach-like demonstration of the skills library."""

from __future__ import annotations

import click


@click.command()
def demo() -> None:
    """Fit a taught motion, generalise it to a new goal and print the result as a table."""
    click.echo("demo: not yet available")
