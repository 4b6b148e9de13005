"""``cell layout submit``, ``cell jobs ...`` and real ``cell worker`` processes: a worker killed
with SIGKILL mid-job, another picks the job up and it finishes exactly once; a paused (zombie)
worker cannot overwrite the newer attempt; cancel with the process executor; pick-up latency."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from click.testing import CliRunner
from filelock import FileLock, Timeout

from console.cli import cell
from engine.jobs import Job, JobQueue
from engine.store import Database

CELL = [sys.executable, "-c", "from console.cli import main; main()"]


def _cli(home: Path, *args: str) -> tuple[int, str, str]:
    result = CliRunner().invoke(cell, [*args, "--home", str(home)])
    return result.exit_code, result.stdout, result.stderr


@pytest.fixture()
def problem(tmp_path: Path) -> Path:
    result = CliRunner().invoke(cell, ["layout", "example", "modular"])
    assert result.exit_code == 0
    path = tmp_path / "modular.yaml"
    path.write_text(result.stdout)
    return path


class WorkerProcess:
    """A real ``cell worker`` subprocess logging into a file."""

    def __init__(self, home: Path, log: Path, *extra: str) -> None:
        self.log = log
        self._file = log.open("wb")
        self.proc = subprocess.Popen([*CELL, "worker", "--home", str(home), "--poll", "0.1",
                                      "--lease", "1.5", *extra],
                                     stdout=subprocess.DEVNULL, stderr=self._file,
                                     start_new_session=True)

    def wait_ready(self, timeout: float = 20.0) -> None:
        deadline = time.monotonic() + timeout
        while b"kinds ['layout'" not in self.log.read_bytes():
            assert self.proc.poll() is None, self.log.read_text()
            assert time.monotonic() < deadline, self.log.read_text()
            time.sleep(0.05)

    def signal(self, sig: int) -> None:
        self.proc.send_signal(sig)

    def close(self) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGKILL)
        code = self.proc.wait(timeout=10.0)
        self._file.close()
        return code


@pytest.fixture()
def workers() -> Iterator[list[WorkerProcess]]:
    started: list[WorkerProcess] = []
    yield started
    for w in started:
        w.close()


def _wait(queue: JobQueue, job_id: str, done: bool = False, iteration: int = 0,
          timeout: float = 30.0) -> Job:
    deadline = time.monotonic() + timeout
    while True:
        job = queue.get(job_id)
        it = (job.progress or {}).get("iteration") or 0
        if (done and job.done) or (not done and job.state == "running" and it >= iteration):
            return job
        assert time.monotonic() < deadline, job
        time.sleep(0.05)


def _submit(home: Path, problem: Path, starts: int) -> str:
    code, out, err = _cli(home, "layout", "submit", str(problem), "--starts", str(starts),
                          "--json")
    assert code == 0, err
    return str(json.loads(out)["job"]["id"])


NO_WORKER = "no worker running — start one with `cell worker`"


def test_submit_ls_show_cancel_result_without_a_worker(tmp_path: Path, problem: Path) -> None:
    home = tmp_path / "home"
    code, out, err = _cli(home, "layout", "submit", str(problem), "--starts", "2")
    assert code == 0 and err == f"note: {NO_WORKER}\n"
    job_id = out.strip()
    code, out, _ = _cli(home, "jobs", "ls")
    assert code == 0 and job_id in out and "queued" in out and "modular.yaml" in out
    assert out.splitlines()[-1] == NO_WORKER                  # a queued job waits for nobody
    code, out, _ = _cli(home, "jobs", "show", job_id)
    assert f"state: queued; {NO_WORKER}" in out
    code, out, _ = _cli(home, "jobs", "status")
    assert code == 0 and out.splitlines() == [NO_WORKER, "jobs: 1 queued"]
    code, out, _ = _cli(home, "jobs", "ls", "--json")
    doc = json.loads(out)
    assert doc["schema_version"] == 1 and doc["jobs"][0]["id"] == job_id
    code, out, _ = _cli(home, "jobs", "show", job_id[:14], "--json")
    assert code == 0 and json.loads(out)["events"][0]["event"] == "submitted"
    code, _, err = _cli(home, "jobs", "result", job_id)
    assert code == 3 and "no result" in err
    code, out, _ = _cli(home, "jobs", "cancel", job_id)
    assert code == 0 and "cancelled" in out
    code, out, _ = _cli(home, "jobs", "watch", job_id, "--json")
    assert code == 6 and json.loads(out.splitlines()[-1])["job"]["state"] == "cancelled"
    assert _cli(home, "jobs", "show", "nope")[0] == 3
    code, out, _ = _cli(home, "jobs", "prune", "--days", "0", "--json")
    assert code == 0 and json.loads(out)["removed"] == [job_id]
    bad = tmp_path / "bad.yaml"
    bad.write_text("hexapods: 3\n")
    code, _, err = _cli(home, "layout", "submit", str(bad))
    assert code == 2 and "not a usable layout problem" in err


def test_killed_worker_job_is_requeued_and_finishes_exactly_once(
        tmp_path: Path, problem: Path, workers: list[WorkerProcess]) -> None:
    home = tmp_path / "home"
    queue = JobQueue(Database(home / "store"))
    first = WorkerProcess(home, tmp_path / "w1.log")
    workers.append(first)
    job_id = _submit(home, problem, 24)
    running = _wait(queue, job_id, iteration=30)  # mid-job: IPOPT iterations are stored
    assert running.attempt == 1
    first.signal(signal.SIGKILL)
    assert first.close() == -signal.SIGKILL
    second = WorkerProcess(home, tmp_path / "w2.log")
    workers.append(second)
    job = _wait(queue, job_id, done=True)
    assert job.state == "succeeded", (job, second.log.read_text())
    assert [a["outcome"] for a in job.attempts] == ["lease_expired", "succeeded"]
    assert job.attempts[0]["worker"] != job.attempts[1]["worker"]
    events = [e["event"] for e in queue.events(job_id)]
    assert events.count("finished") == 1 and events.count("picked") == 2
    assert {r["attempt"] for r in queue.progress_history(job_id)} == {1, 2}
    result = queue.result(job_id)
    assert result["status"] == "optimal" and job.summary and job.summary["valid"] is True
    from sim.layout.problem import problem_from_doc
    from sim.layout.solution import LayoutSolution

    solution = LayoutSolution.from_dict(result)
    assert solution.valid and problem_from_doc(queue.params(job_id)).n_hexapods == \
        len(solution.bases)

    # the warm worker picks a new job up within a second
    latencies = []
    for _ in range(2):
        quick = _submit(home, problem, 1)
        done = _wait(queue, quick, done=True)
        assert done.state == "succeeded" and done.started_at is not None
        latencies.append(done.started_at - done.submitted_at)
    assert max(latencies) < 1.0, latencies

    code, out, _ = _cli(home, "jobs", "watch", job_id)
    assert code == 0 and "succeeded" in out
    out_file = tmp_path / "solution.json"
    code, _, _ = _cli(home, "jobs", "result", job_id, "--out", str(out_file))
    assert code == 0 and json.loads(out_file.read_text())["status"] == "optimal"
    second.signal(signal.SIGTERM)  # graceful: idle, so it exits at once
    assert second.proc.wait(timeout=10.0) == 0
    assert "stopped after 3 job(s)" in second.log.read_text()


def test_status_names_the_live_worker_and_stop_worker_stops_it(
        tmp_path: Path, problem: Path, workers: list[WorkerProcess]) -> None:
    home = tmp_path / "home"
    w = WorkerProcess(home, tmp_path / "w.log")
    workers.append(w)
    w.wait_ready()
    queue = JobQueue(Database(home / "store"))
    job = _wait(queue, _submit(home, problem, 1), done=True)
    assert job.state == "succeeded" and job.summary is not None
    code, out, _ = _cli(home, "jobs", "status", "--json")
    doc = json.loads(out)
    assert code == 0 and doc["line"] == f"1 worker alive (pid {w.proc.pid})"
    assert [x["pid"] for x in doc["workers"]] == [w.proc.pid] and doc["jobs"] == {"succeeded": 1}
    # figures keep three significant digits (issue 13: "objective 0" for 0.00148)
    code, out, _ = _cli(home, "jobs", "show", job.id)
    objective = float(job.summary["objective"])
    assert f"objective {objective:.3g}," in out and f"{objective:.3g}" != "0"
    code, out, _ = _cli(home, "jobs", "stop-worker", str(w.proc.pid))
    assert code == 0 and out.startswith(f"worker {doc['workers'][0]['id']} (pid {w.proc.pid}) "
                                        "asked to stop")
    assert w.proc.wait(timeout=20.0) == 0                     # a graceful stop
    code, out, _ = _cli(home, "jobs", "status")
    assert out.splitlines()[0] == NO_WORKER
    code, _, err = _cli(home, "jobs", "stop-worker", "12345678")
    assert code == 3 and "`cell jobs status` lists the workers" in err


def _pause_outside_the_lock(worker: WorkerProcess, lock_path: Path) -> None:
    """SIGSTOP the worker, but not while it holds the store lock (a process paused inside a
    transaction blocks every writer until it resumes: the lock has no lease)."""
    for _ in range(100):
        worker.signal(signal.SIGSTOP)
        lock = FileLock(str(lock_path))
        try:
            lock.acquire(timeout=0.05)
            lock.release()
            return
        except Timeout:
            worker.signal(signal.SIGCONT)
            time.sleep(0.01)
    raise AssertionError("the worker always held the store lock")


def test_paused_zombie_worker_cannot_overwrite_the_newer_attempt(
        tmp_path: Path, problem: Path, workers: list[WorkerProcess]) -> None:
    home = tmp_path / "home"
    queue = JobQueue(Database(home / "store"))
    zombie = WorkerProcess(home, tmp_path / "zombie.log")
    workers.append(zombie)
    zombie.wait_ready()
    job_id = _submit(home, problem, 20)
    _wait(queue, job_id, iteration=20)
    _pause_outside_the_lock(zombie, home / "store" / "store.lock")
    second = WorkerProcess(home, tmp_path / "w2.log")
    workers.append(second)
    job = _wait(queue, job_id, done=True)
    assert job.state == "succeeded" and job.attempt == 2
    zombie.signal(signal.SIGCONT)  # wakes up believing it still holds attempt 1
    deadline = time.monotonic() + 20.0
    while "lost its lease" not in zombie.log.read_text():
        assert time.monotonic() < deadline, zombie.log.read_text()
        time.sleep(0.1)
    after = queue.get(job_id)
    assert after.state == "succeeded" and after.attempt == 2 and after.finished_at == \
        job.finished_at
    assert [e["event"] for e in queue.events(job_id)].count("finished") == 1


def _children_of(pid: int) -> list[int]:
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")
def test_process_executor_cancel_and_child_exits_with_its_worker(
        tmp_path: Path, problem: Path, workers: list[WorkerProcess]) -> None:
    """Cancel stops a job running in the spawned child; and (regression pin) the child of a
    SIGKILLed worker exits instead of running on forever."""
    home = tmp_path / "home"
    queue = JobQueue(Database(home / "store"))
    w = WorkerProcess(home, tmp_path / "w.log", "--executor", "process")
    workers.append(w)
    job_id = _submit(home, problem, 200)
    _wait(queue, job_id, iteration=10)
    code, out, _ = _cli(home, "jobs", "cancel", job_id)
    assert code == 0 and "cancel requested" in out
    t0 = time.monotonic()
    job = _wait(queue, job_id, done=True, timeout=10.0)
    assert job.state == "cancelled" and time.monotonic() - t0 < 2.0

    second = _submit(home, problem, 200)
    _wait(queue, second, iteration=10)
    children = _children_of(w.proc.pid)
    assert children
    w.close()  # SIGKILL
    deadline = time.monotonic() + 5.0
    while any(Path(f"/proc/{c}").exists() and "Z" not in
              Path(f"/proc/{c}/stat").read_text().rsplit(")", 1)[1].split()[0]
              for c in children):
        assert time.monotonic() < deadline, "the executor's child outlived its worker"
        time.sleep(0.1)


def test_sigterm_releases_the_running_job_after_the_grace_time(
        tmp_path: Path, problem: Path, workers: list[WorkerProcess]) -> None:
    home = tmp_path / "home"
    queue = JobQueue(Database(home / "store"))
    w = WorkerProcess(home, tmp_path / "w.log", "--grace", "0.3")
    workers.append(w)
    job_id = _submit(home, problem, 200)
    _wait(queue, job_id, iteration=10)
    w.signal(signal.SIGTERM)
    assert w.proc.wait(timeout=10.0) == 0, w.log.read_text()
    job = queue.get(job_id)
    assert job.state == "queued" and [a["outcome"] for a in job.attempts] == ["released"]
    assert "released to the queue" in w.log.read_text()
