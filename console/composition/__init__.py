"""The composition root: the only place where :mod:`engine` and :mod:`sim` meet, and the only
console package that may import :mod:`sim`.

Its modules build objects and pass them, and decide nothing: the use cases are in
:mod:`engine.operations`, the simulated cell's own knowledge (plans, reach, its files) in
:mod:`sim.cell`, the layout optimiser and the layout search in :mod:`sim.layout` and
:mod:`sim.search`, the front ends in :mod:`console.commands` and :mod:`console.tui`.

* :mod:`~console.composition.cells` -- the cell for a run (``cell run``/``cell check``), for
  the ``cell sim`` commands and for the cell server: the workspace's simulated cell, a served
  one, or the engine's fake cell;
* :mod:`~console.composition.sim` -- ``cell init`` and ``cell sim``: the reconfiguration
  operations with the simulation's plots;
* :mod:`~console.composition.server` -- the cell server serving the workspace's simulated cell;
* :mod:`~console.composition.tui` -- the console app (``cell`` with no arguments) and its cell;
* :mod:`~console.composition.layout` -- ``cell layout``: the optimiser's entry points;
* :mod:`~console.composition.jobs` -- the job kinds the worker runs;
* :mod:`~console.composition.search` -- the layout search's pool task.
"""
