"""``cell worker``, ``cell jobs ...`` and ``cell layout submit``: background jobs.

* ``cell worker [--once] [--poll S] [--lease S] [--executor inline|process] [--grace S]`` runs
  queued jobs until SIGTERM/SIGINT (graceful: the running job gets ``--grace`` seconds, then
  goes back to the queue); log lines on stderr. Run it as its own service (systemd unit in
  ``docs/cell-worker.service``) or in tmux, never from a console.
* ``cell layout submit PROBLEM [--starts K] [--seed S]`` queues a layout job (the problem is
  checked now and stored in the job) and prints its id.
* ``cell jobs ls|show ID|watch ID|cancel ID|result ID [--out FILE]|prune|status|stop-worker W``,
  all with ``--json``
  (``watch --json`` prints NDJSON: one line per progress record, then the job). ``ID`` may be a
  unique prefix. A listing with queued jobs, ``show`` of a queued job and ``status`` say
  whether a worker is alive (its heartbeat), else "no worker running — start one with
  `cell worker`".

Exit codes: 0 ok, 1 error, 2 bad input, 3 no such job / no result, 5 store busy; ``watch``
exits 6 when the job failed or was cancelled.
"""

from __future__ import annotations

import json
import logging
import sys
import time
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import click

from engine.errors import BadInput
from engine.jobs import (
    EXECUTORS,
    NO_WORKER,
    Job,
    JobQueue,
    Worker,
    figure,
    list_workers,
    make_executor,
    progress_text,
    request_stop,
    summary_text,
    worker_line,
)

from ._common import data_command, emit, home_option, open_store, print_table

#: Exit code of ``cell jobs watch`` for a failed or cancelled job.
JOB_FAILED = 6


def _queue(home: str | None) -> JobQueue:
    return JobQueue(open_store(home).db)


def _when(t: float | None) -> str:
    if t is None:
        return "-"
    return datetime.fromtimestamp(t, tz=UTC).strftime("%Y-%m-%d %H:%M:%S")


def _progress_text(job: Job) -> str:
    return progress_text(job.progress)


def _show_text(job: Job, workers: str = "") -> str:
    lines = [f"job {job.id} ({job.kind}) {job.label}", f"  state: {job.state}"
             + (" (cancel requested)" if job.cancel_requested and not job.done else "")
             + (f"; {workers}" if job.state == "queued" and workers else ""),
             f"  submitted: {_when(job.submitted_at)} by {job.submitted_by}",
             f"  started: {_when(job.started_at)}, finished: {_when(job.finished_at)}",
             f"  progress: {_progress_text(job)}"]
    if job.progress and job.progress.get("message"):
        lines.append(f"  last message: {job.progress['message']}")
    if job.state == "running":
        lines.append(f"  lease: {job.lease_owner} until {_when(job.lease_expires)}")
    if job.summary:
        lines.append("  summary: " + summary_text(job.summary))
    if job.error:
        lines.append(f"  error: {job.error}")
    lines.append(f"  attempts ({len(job.attempts)}):")
    for a in job.attempts:
        lines.append(f"    {a['attempt']}: {a['worker']} {_when(a['started_at'])} -> "
                     f"{_when(a['ended_at'])} {a['outcome'] or 'running'}")
    return "\n".join(lines)


# -- cell worker ------------------------------------------------------------------------------
@click.command()
@home_option
@click.option("--once", is_flag=True, help="Exit when no job can be picked.")
@click.option("--poll", type=click.FloatRange(min=0.01), default=0.25, show_default=True,
              help="Seconds between two looks at the queue.")
@click.option("--lease", type=click.FloatRange(min=0.3), default=15.0, show_default=True,
              help="Lease of a running job (s); a worker silent this long is presumed dead.")
@click.option("--grace", type=click.FloatRange(min=0.0), default=10.0, show_default=True,
              help="Seconds a running job gets to finish on SIGTERM before it is re-queued.")
@click.option("--executor", type=click.Choice(list(EXECUTORS)), envvar="CELL_EXECUTOR",
              default="inline", show_default=True,
              help="Where jobs run: in this process, or in a spawned child process "
                   "($CELL_EXECUTOR).")
@click.option("-v", "--verbose", is_flag=True, help="Debug log lines.")
def worker(home: str | None, once: bool, poll: float, lease: float, grace: float,
           executor: str, verbose: bool) -> None:
    """Run queued jobs (layout optimisation) until stopped; log on stderr.

    A long-running process of its own (systemd unit or tmux), not a child of a console:
    jobs keep running when an SSH session ends. SIGTERM stops it gracefully.
    """
    from console.composition.jobs import registry

    logging.basicConfig(stream=sys.stderr, level=logging.DEBUG if verbose else logging.INFO,
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    try:
        db = open_store(home).db
        w = Worker(db, registry(), make_executor(executor), poll,
                   lease=lease, grace=grace)
    except BadInput as exc:
        raise click.BadParameter(str(exc)) from None
    w.install_signal_handlers()
    w.run(once=once)


# -- cell layout submit -----------------------------------------------------------------------
@click.command("submit")
@click.argument("problem", type=click.Path(dir_okay=False))
@click.option("--starts", type=click.IntRange(min=1), default=None,
              help="Number of starts K (best of K); default from the problem file.")
@click.option("--seed", type=click.IntRange(min=0), default=None,
              help="Seed of the multi-start rng; default from the problem file.")
@data_command
def layout_submit(problem: str, starts: int | None, seed: int | None, home: str | None,
                  as_json: bool) -> None:
    """Queue a layout optimisation of PROBLEM for `cell worker`; prints the job id."""
    from console.composition.layout import submit_layout

    queue = _queue(home)
    submitted(queue, submit_layout(queue, problem, starts=starts, seed=seed), as_json)


def submitted(queue: JobQueue, job: Job, as_json: bool) -> None:
    """Print the id of a job just queued, and on stderr whether a worker will run it."""
    line = worker_line(queue.db)
    emit({"job": job.to_dict(), "workers": line}, as_json, lambda: click.echo(job.id))
    if line.startswith(NO_WORKER):
        click.echo(f"note: {line}", err=True)


# -- cell jobs --------------------------------------------------------------------------------
@click.group()
def jobs() -> None:
    """Background jobs: list, show, watch, cancel, results.

    \b
    Exit codes: 0 ok, 1 error, 2 bad input, 3 no such job or result, 5 store busy,
    6 (watch) the job failed or was cancelled.
    """


@jobs.command("ls")
@click.option("--state", "states", multiple=True,
              type=click.Choice(["queued", "running", "succeeded", "failed", "cancelled"]),
              help="Only jobs in this state (repeatable).")
@data_command
def jobs_ls(states: tuple[str, ...], home: str | None, as_json: bool) -> None:
    """List the jobs, oldest first."""
    queue = _queue(home)
    items = queue.list_jobs(states or None)
    workers = [w.to_dict() for w in list_workers(queue.db)]

    def human() -> None:
        if not items:
            click.echo("no jobs")
            return
        print_table(["id", "kind", "state", "submitted (UTC)", "progress", "label"],
                    [[j.id, j.kind, j.state, _when(j.submitted_at), _progress_text(j), j.label]
                     for j in items])
        _worker_hint(queue, items)

    emit({"jobs": [j.to_dict() for j in items], "workers": workers}, as_json, human)


def _worker_hint(queue: JobQueue, items: list[Job]) -> None:
    """Under a listing with queued jobs: whether a worker is alive to run them."""
    if any(j.state == "queued" for j in items):
        click.echo(worker_line(queue.db))


@jobs.command("status")
@data_command
def jobs_status(home: str | None, as_json: bool) -> None:
    """Workers (alive or not, from their heartbeats) and the number of jobs per state."""
    queue = _queue(home)
    workers = list_workers(queue.db)
    counts: dict[str, int] = {}
    for j in queue.list_jobs():
        counts[j.state] = counts.get(j.state, 0) + 1

    def human() -> None:
        click.echo(worker_line(queue.db))
        for w in workers:
            doing = f"running job {w.job}" if w.job else "idle"
            state = ("stopping" if w.stop_requested else "alive") if w.alive else "gone"
            click.echo(f"  {w.id}  {state}  {doing}  since {_when(w.started_at)}, last beat "
                       f"{_when(w.beat_at)}")
        click.echo("jobs: " + (", ".join(f"{n} {s}" for s, n in counts.items()) or "none"))

    emit({"workers": [w.to_dict() for w in workers], "jobs": counts,
          "line": worker_line(queue.db)}, as_json, human)


@jobs.command("stop-worker")
@click.argument("worker")
@data_command
def jobs_stop_worker(worker: str, home: str | None, as_json: bool) -> None:
    """Ask WORKER (its id or pid, from `cell jobs status`) to stop gracefully: its running
    job gets its grace time, then goes back to the queue."""
    w = request_stop(_queue(home).db, worker)
    emit({"worker": w.to_dict()}, as_json,
         lambda: click.echo(f"worker {w.id} (pid {w.pid}) asked to stop"
                            + ("" if w.alive else "; its heartbeat is old, it may be gone")))


@jobs.command("show")
@click.argument("job_id")
@data_command
def jobs_show(job_id: str, home: str | None, as_json: bool) -> None:
    """State, progress, attempts and events of one job."""
    queue = _queue(home)
    job = queue.get(job_id)
    events = queue.events(job.id)
    workers = worker_line(queue.db)
    emit({"job": job.to_dict(), "events": events, "workers": workers,
          "progress_records": len(queue.progress_history(job.id))}, as_json,
         lambda: click.echo(_show_text(job, workers)))


@jobs.command("cancel")
@click.argument("job_id")
@data_command
def jobs_cancel(job_id: str, home: str | None, as_json: bool) -> None:
    """Cancel a queued job, or ask a running one to stop."""
    job = _queue(home).cancel(job_id)

    def human() -> None:
        if job.state == "cancelled":
            click.echo(f"job {job.id} cancelled")
        elif job.done:
            click.echo(f"job {job.id} already {job.state}; nothing to cancel")
        else:
            click.echo(f"job {job.id}: cancel requested; its worker stops it shortly")

    emit({"job": job.to_dict()}, as_json, human)


@jobs.command("result")
@click.argument("job_id")
@click.option("--out", type=click.Path(dir_okay=False, writable=True),
              help="Write the result JSON to this file.")
@data_command
def jobs_result(job_id: str, out: str | None, home: str | None, as_json: bool) -> None:
    """The result of a succeeded job (JSON), on stdout or into --out FILE."""
    queue = _queue(home)
    job = queue.get(job_id)
    result = queue.result(job.id)
    text = json.dumps(result, indent=2)
    if out:
        Path(out).write_text(text + "\n", encoding="utf-8")
        click.echo(f"result of {job.id} written to {out}", err=True)
        if as_json:
            emit({"job": job.to_dict(), "out": out}, True, lambda: None)
        return
    if as_json:
        emit({"job": job.to_dict(), "result": result}, True, lambda: None)
    else:
        click.echo(text)


@jobs.command("prune")
@click.option("--days", type=click.FloatRange(min=0.0), default=30.0, show_default=True,
              help="Delete finished jobs that ended more than this many days ago.")
@data_command
def jobs_prune(days: float, home: str | None, as_json: bool) -> None:
    """Delete old finished jobs (queued and running jobs are never touched)."""
    removed = _queue(home).prune(days * 86400.0)
    emit({"removed": removed}, as_json, lambda: click.echo(f"{len(removed)} job(s) removed"))


@jobs.command("watch")
@click.argument("job_id")
@click.option("--interval", type=click.FloatRange(min=0.05), default=0.2, show_default=True,
              help="Seconds between two reads of the store.")
@click.option("--timeout", type=click.FloatRange(min=0.0), default=None,
              help="Give up after this many seconds (exit 1).")
@data_command
def jobs_watch(job_id: str, interval: float, timeout: float | None, home: str | None,
               as_json: bool) -> None:
    """Follow a job until it ends: a progress bar (iteration, objective, violation), or
    NDJSON progress records with --json. Exit 0 succeeded, 6 failed or cancelled."""
    queue = _queue(home)
    full = queue.get(job_id).id
    deadline = None if timeout is None else time.monotonic() + timeout
    job = _watch_json(queue, full, interval, deadline) if as_json else \
        _watch_bar(queue, full, interval, deadline)
    if not job.done:
        click.echo(f"error: job {job.id} still {job.state} after {timeout:g} s", err=True)
        sys.exit(1)
    if job.state != "succeeded":
        sys.exit(JOB_FAILED)


def _watch_json(queue: JobQueue, job_id: str, interval: float,
                deadline: float | None) -> Job:
    last_t: float | None = None
    while True:
        job = queue.get(job_id)
        rec = job.progress
        if rec is not None and rec["t"] != last_t:
            last_t = rec["t"]
            click.echo(json.dumps({"progress": rec}))
        if job.done or (deadline is not None and time.monotonic() > deadline):
            click.echo(json.dumps({"schema_version": 1, "job": job.to_dict()}))
            return job
        time.sleep(interval)


def _watch_bar(queue: JobQueue, job_id: str, interval: float,
               deadline: float | None) -> Job:
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    console = Console(stderr=False)
    columns: list[Any] = [TextColumn("{task.description}"), BarColumn(bar_width=24),
                          TextColumn("{task.percentage:>3.0f}%"), TimeElapsedColumn(),
                          TextColumn("{task.fields[detail]}")]
    with Progress(*columns, console=console, transient=False) as bar:
        task = bar.add_task(job_id[-6:], total=None, detail="")
        while True:
            job = queue.get(job_id)
            p = job.progress or {}
            parts: list[str] = [job.state]
            if p.get("iteration") is not None:
                parts.append(f"it {p['iteration']}")
            if p.get("objective") is not None:
                parts.append(f"f {figure(p['objective'])}")
            if p.get("violation") is not None:
                parts.append(f"viol {p['violation']:.1e}")
            if p.get("message"):
                parts.append(str(p["message"])[:60])
            frac = 1.0 if job.state == "succeeded" else p.get("fraction")
            bar.update(task, total=None if frac is None else 1.0, completed=frac or 0.0,
                       detail=" ".join(parts))
            if job.done or (deadline is not None and time.monotonic() > deadline):
                break
            time.sleep(interval)
    click.echo(f"job {job.id}: {job.state}" + (f" ({job.error})" if job.error else ""))
    return job
