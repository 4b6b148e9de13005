"""The operator console (Textual): Teach, Skills, Sequences, Jobs and Cell screens.

Build the app with :func:`console.tui.app.make_app` (the ``cell`` command with no arguments
and the tests use it); :mod:`console.composition.tui` wires the simulated or fake cell in.
"""
