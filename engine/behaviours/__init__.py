"""Behaviours: FlexBE-like assembly sequences executed on `transitions` (issue 6)."""
