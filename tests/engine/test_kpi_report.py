"""The KPI report use case (engine.operations.kpi): which runs it is over (the last N ended
runs of a behaviour; a run in progress is counted apart), its text, and the n/a notes."""

from __future__ import annotations

import threading
import time
from pathlib import Path
from typing import Any

import pytest

from engine.behaviours.executor import Executor, RunOptions
from engine.behaviours.format import load_tree
from engine.behaviours.operator import OperatorMode
from engine.behaviours.runs import RunResult
from engine.errors import BadInput
from engine.fake import default_fake_cell
from engine.kpi import kpi_statistics
from engine.operations.kpi import kpi_report, na_notes, report_lines, select_runs
from engine.operations.runs_supervise import supervise
from engine.store import SkillStore

#: Asks the operator first (a run that stays in progress until answered), then measures.
CHECKED = """\
parameters:
  h: {type: number, default: 11.0}
outcomes: [finished, failed]
states:
  ask:
    type: confirm
    args: {message: "Measure?"}
    transitions: {confirmed: heat_shield, rejected: failed, failed: failed}
  heat_shield:
    type: measure
    args: {kpi: heat_shield_height, value: $param.h, lsl: 10.5, usl: 11.5, unit: mm}
    transitions: {ok: finished, nok: failed, failed: failed}
"""
GAUGE = """\
parameters:
  h: {type: number, default: 11.0}
outcomes: [finished, failed]
states:
  heat_shield:
    type: measure
    args: {kpi: heat_shield_height, value: $param.h, lsl: 10.5, usl: 11.5, unit: mm}
    transitions: {ok: finished, nok: failed, failed: failed}
"""


def _run(tmp_path: Path, store: SkillStore, name: str, text: str, h: float,
         operator: OperatorMode = "none") -> RunResult:
    path = tmp_path / f"{name}.yaml"
    path.write_text(text)
    options = RunOptions(autonomy="full", params={"h": h}, tick=0.05, operator=operator)
    return Executor(load_tree(path, tmp_path), cell=default_fake_cell(), store=store,
                    options=options).run()


def test_the_report_is_over_the_last_n_ended_runs_and_says_which(tmp_path: Path) -> None:
    store = SkillStore(tmp_path / "store")
    for h in (10.9, 11.0, 11.1, 11.2):
        assert _run(tmp_path, store, "gauge", GAUGE, h).status == "finished"
    _run(tmp_path, store, "other", GAUGE, 11.4)
    every = select_runs(store, behaviour="gauge")
    assert len(every.runs) == 4 and every.in_progress == ()
    last = select_runs(store, behaviour="gauge", last=2)
    assert [r.run for r in last.runs] == [r.run for r in every.runs[-2:]]
    report = kpi_report(store, last)
    (k,) = report.rate.kpis
    assert k.values == pytest.approx((11.1, 11.2)) and report.rate.behaviours == ("gauge",)
    doc = report.to_dict()
    assert doc["run_ids"] == [r.run for r in last.runs] and doc["last"] == 2
    assert doc["kpis"][0]["n"] == 2 and doc["in_progress"] == []
    assert kpi_report(store).rate.runs == 5                    # every behaviour
    with pytest.raises(BadInput, match="number of runs to report on to be >= 1, got 0"):
        select_runs(store, last=0)


def test_a_run_in_progress_is_counted_apart_until_it_ended(tmp_path: Path) -> None:
    store = SkillStore(tmp_path / "store")
    _run(tmp_path, store, "checked", GAUGE, 11.0)       # one ended run of it (no question)
    result: list[RunResult] = []
    worker = threading.Thread(target=lambda: result.append(
        _run(tmp_path, store, "checked", CHECKED, 11.3, operator="store")))
    worker.start()
    try:
        end = time.monotonic() + 20
        while not select_runs(store, behaviour="checked").in_progress:
            assert time.monotonic() < end, "the run never showed as in progress"
            time.sleep(0.02)
        going = select_runs(store, behaviour="checked")
        report = kpi_report(store, going)
        assert report.rate.runs == 1 and report.rate.kpis[0].n == 1
        assert report_lines(report)[0] == ("runs: 1 (checked), finished: 1 (100.0 %), 1 in "
                                           "progress (not counted)")
    finally:
        while worker.is_alive():
            supervise(store, "confirm", user="test", wait=1.0)
            worker.join(0.2)
    assert result and result[0].status == "finished"
    after = select_runs(store, behaviour="checked")
    assert after.in_progress == () and len(after.runs) == 2 and after.key != going.key
    assert kpi_report(store, after).rate.kpis[0].values == pytest.approx((11.0, 11.3))


def test_na_notes_name_every_kpi_of_a_reason_once() -> None:
    recs: list[dict[str, Any]] = [{"name": n, "value": 11.0, "lsl": 10.5, "usl": 11.5, "unit": "mm"}
            for n in ("a", "b") for _ in range(3)]
    recs += [{"name": "c", "value": 1.0, "binary": True, "ok": True},
             {"name": "d", "value": 11.0, "lsl": None, "usl": 11.5},
             {"name": "d", "value": 11.2, "lsl": None, "usl": 11.5}]
    notes = na_notes(kpi_statistics(recs))
    assert notes == ["n/a a, b: sigma = 0: all 3 values are equal (no spread to estimate)",
                     "n/a d: no LSL given (the measure state's lsl/usl)",
                     "n/a c: binary OK/NOK, success rate only"]
    assert na_notes(kpi_statistics(recs), width=30)[-1] == "n/a OK/NOK KPIs: success rate only"
