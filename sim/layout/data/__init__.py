"""Shipped collision meshes (metres, workpiece frame) for the layout examples."""
