"""The guiding status line: mode (joint or Cartesian), selected axis and step size."""

from __future__ import annotations

from rich.text import Text
from textual.reactive import reactive
from textual.widgets import Static

JOINT_AXES = tuple(f"q{i}" for i in range(1, 8))
CARTESIAN_AXES = ("x", "y", "z", "rx", "ry", "rz")
#: Step sizes offered: joint [rad] and Cartesian translation [m] (rotation uses 10x in rad).
JOINT_STEPS = (0.005, 0.01, 0.02, 0.05, 0.1)
CARTESIAN_STEPS = (0.001, 0.002, 0.005, 0.01, 0.02, 0.05)


class GuideBar(Static):
    """One line: ``guide joint q3 ±0.020 rad  (g mode, ,/. axis, ←/→ move, -/+ step)``."""

    DEFAULT_CSS = """
    GuideBar { height: 1; padding: 0 1; background: $boost; }
    """

    mode: reactive[str] = reactive("joint")
    axis: reactive[int] = reactive(0)
    step_index: reactive[int] = reactive(2)
    enabled: reactive[bool] = reactive(False)

    @property
    def axes(self) -> tuple[str, ...]:
        return JOINT_AXES if self.mode == "joint" else CARTESIAN_AXES

    @property
    def step(self) -> float:
        """Current step [rad or m]; Cartesian rotations use ten times the value in rad."""
        steps = JOINT_STEPS if self.mode == "joint" else CARTESIAN_STEPS
        value = steps[min(self.step_index, len(steps) - 1)]
        if self.mode == "cartesian" and self.axis >= 3:
            value *= 10.0
        return value

    def unit(self) -> str:
        return "m" if self.mode == "cartesian" and self.axis < 3 else "rad"

    def render(self) -> Text:
        text = Text("guide ", style="bold")
        text.append(f"{self.mode} {self.axes[self.axis % len(self.axes)]} "
                    f"±{self.step:.3f} {self.unit()}", style="bold cyan")
        if not self.enabled:
            text.append("  (switch 1 on to guide)", style="yellow")
        text.append("  g mode ,/. axis ←/→ move -/+ step", style="grey62")
        return text
