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
    """Cells of one row: id, kind, state, progress, iteration, objective, violation, age."""
    p = job.progress or {}
    frac = p.get("fraction")
    if job.state == "succeeded":
        frac = 1.0
    it = p.get("iteration")
    obj = p.get("objective")
    vio = p.get("violation")
    done = job.summary or {}
    if job.state == "succeeded":   # the result's figures, not the last progress record's
        it = done.get("iterations", it)
        obj = done.get("objective", obj)
        vio = done.get("max_violation", vio)
    age = time.time() - job.submitted_at
    return (job.id[-10:], job.label[:14] or job.kind, job.state + (" ✕" if job.cancel_requested
                                                               and not job.done else ""),
            bar(frac), "-" if it is None else str(it),
            figure(obj),
            "-" if vio is None else f"{float(vio):.1e}", f"{age / 60:.0f}m")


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
        self.add_columns("id", "label", "state", "progress", "it", "objective", "viol", "age")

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
