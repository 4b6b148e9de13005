"""Every job with its state and a progress bar (iteration, objective, constraint violation)."""

from __future__ import annotations

import time

from textual.widgets import DataTable

from engine.jobs import Job, figure


def bar(fraction: float | None, width: int = 10) -> str:
    """A text progress bar ``█████░░░░░ 50%`` (``-`` when unknown)."""
    if fraction is None:
        return "-"
    f = min(max(float(fraction), 0.0), 1.0)
    full = int(round(f * width))
    return "█" * full + "░" * (width - full) + f" {100 * f:3.0f}%"


def job_row(job: Job) -> tuple[str, ...]:
    """Cells of one row: id and label whole (the id is what `cell jobs show` takes), state,
    progress, objective, age; the iteration and the constraint violation are on the job line
    under the table (an 80-column row has no room for them beside a whole id)."""
    p = job.progress or {}
    frac = p.get("fraction")
    if job.state == "succeeded":
        frac = 1.0
    obj = p.get("objective")
    done = job.summary or {}
    if job.state == "succeeded":   # the result's figures, not the last progress record's
        obj = done.get("objective", obj)
    age = time.time() - job.submitted_at
    return (job.id, job.label or job.kind, job.state + (" ✕" if job.cancel_requested
                                                        and not job.done else ""),
            bar(frac, width=5), figure(obj), f"{age / 60:.0f}m")


class JobTable(DataTable[str]):
    """Rows keyed by job id, newest first."""

    DEFAULT_CSS = """
    JobTable { height: 1fr; border: round $secondary; }
    """

    def __init__(self, **kwargs: object) -> None:
        super().__init__(cursor_type="row", **kwargs)  # type: ignore[arg-type]
        self.jobs: dict[str, Job] = {}

    def on_mount(self) -> None:
        self.border_title = "Jobs (n submit, c cancel, v results, a accept, w worker)"
        self.add_columns("id", "label", "state", "progress", "objective", "age")

    def show(self, jobs: list[Job]) -> None:
        """Replace the rows (cursor stays on the same job)."""
        current = self.selected_id()
        ordered = sorted(jobs, key=lambda j: -j.submitted_at)
        self.jobs = {j.id: j for j in ordered}
        self.clear()
        for j in ordered:
            self.add_row(*job_row(j), key=j.id)
        ids = [j.id for j in ordered]
        if current in ids:
            self.move_cursor(row=ids.index(current))

    def selected_id(self) -> str | None:
        """Id of the job under the cursor."""
        if self.row_count == 0:
            return None
        key = self.coordinate_to_cell_key(self.cursor_coordinate).row_key.value
        return None if key is None else str(key)
