"""Fixture layout optimisation for passive hexapods (thesis 3.1.2-3.1.4, 4.2).

* :mod:`sim.layout.problem` -- the YAML problem file (:class:`LayoutProblem`).
* :mod:`sim.layout.symbolic` -- CasADi pair function: chain (3.9), criterion (3.15), rows (3.17).
* :mod:`sim.layout.nlp` -- the assembled programme with (3.18)-(3.21) and extra-constraint hook.
* :mod:`sim.layout.optimise` -- multi-start IPOPT solve, statuses, binding constraints.
* :mod:`sim.layout.start` -- the thesis's initial guess (4.2) and the multi-start's start points.
* :mod:`sim.layout.multistart` -- the same multi-start, and batches of problems, as
  independent tasks over a map-like callable (:mod:`sim.layout.tasks`).
* :mod:`sim.layout.jobs` -- layout runs as background jobs: parameters, runs, summaries.
* :mod:`sim.layout.verify` -- independent NumPy re-derivation of top plates and margins.
* :mod:`sim.layout.check` -- ``cell layout check`` (with exact FCL distances for (3.22)).
* :mod:`sim.layout.solution` -- the solution JSON (:class:`LayoutSolution`).
* :mod:`sim.layout.modular` -- the modular test workpiece of 4.2 as a problem generator.
* collisions (3.22), reconfiguration paths (3.23), plots and the headlight example live in
  :mod:`sim.layout.collisions`, :mod:`sim.layout.collision_proxy`, :mod:`sim.layout.paths`,
  :mod:`sim.layout.plots` and :mod:`sim.layout.examples_headlights`.
"""

from __future__ import annotations
