"""Screens of the console: Teach, Skills, Sequences, Jobs, Cell, and the modal dialogs."""
