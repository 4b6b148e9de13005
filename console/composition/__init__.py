"""The console's composition root: wiring of the engine and the simulation, and nothing else.

Each module builds the objects one front end needs and passes them on; the use cases live in
:mod:`engine.operations` and the physics in :mod:`sim`. The only console package that may
import :mod:`sim`.
"""
