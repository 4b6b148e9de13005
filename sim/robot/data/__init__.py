"""Package data of :mod:`sim.robot`: ``panda.yaml`` (published Panda numbers with sources)."""
