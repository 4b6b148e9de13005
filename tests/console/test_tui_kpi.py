"""The KPI view of the Sequences screen (issue 15): Table 4.4 and the terminal Fig. 4.3 of the
selected behaviour's last N runs, at 80x24, following runs that end elsewhere (the engine in
another thread, ``cell run`` in another process) without a key press."""

from __future__ import annotations

import asyncio
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
from _screen_text import screen_text
from _tui_helpers import fake_app, run, until

from console.tui.app import CellConsole
from console.tui.screens.sequences import SequencesScreen
from console.tui.widgets.kpi_view import KpiTable, KpiView
from engine.behaviours.executor import Executor, RunOptions
from engine.behaviours.format import load_tree
from engine.fake import default_fake_cell
from engine.operations.kpi import kpi_report

#: Measures its parameters: two KPIs with limits (heat shield and screw of Table 4.4) and an
#: OK/NOK one.
GAUGE = """\
parameters:
  h: {type: number, default: 11.0}
  s: {type: number, default: 22.3}
outcomes: [finished, failed]
states:
  heat_shield:
    type: measure
    args: {kpi: heat_shield_height, value: $param.h, lsl: 10.5, usl: 11.5, target: 11.0,
           unit: mm}
    transitions: {ok: screw, nok: failed, failed: failed}
  screw:
    type: measure
    args: {kpi: screw_height, value: $param.s, lsl: 21.8, usl: 22.8, target: 22.3, unit: mm}
    transitions: {ok: bulb_holder, nok: failed, failed: failed}
  bulb_holder:
    type: measure
    args: {kpi: bulb_holder_ok, value: true}
    transitions: {ok: finished, nok: failed, failed: failed}
"""
#: Waits, so that it is still going while the view is looked at.
IDLE = """\
outcomes: [finished, failed]
states:
  rest:
    type: wait
    args: {seconds: 0.1}
    transitions: {done: finished, failed: failed}
"""
CELL = Path(sys.executable).with_name("cell")
#: Columns of the Sequences screen's left column (the KPI view is right of it).
LEFT_WIDTH = 30


def _app(tmp_path: Path) -> CellConsole:
    app = fake_app(tmp_path, cell_factory=None, extras={"run_cell": "fake"})
    beh = app.ctx.workspace.behaviours_dir
    beh.mkdir(parents=True, exist_ok=True)
    (beh / "gauge.yaml").write_text(GAUGE)
    (beh / "idle.yaml").write_text(IDLE)
    return app


def _run(app: CellConsole, name: str, params: dict[str, float]) -> None:
    """One run of behaviour ``name`` through the real executor on the fake cell, in this
    process but not through the console."""
    folder = app.ctx.workspace.behaviours_dir
    tree = load_tree(folder / f"{name}.yaml", folder)
    options = RunOptions(autonomy="full", params=params, tick=0.05)
    res = Executor(tree, cell=default_fake_cell(), store=app.ctx.store,
                   options=options).run()
    assert res.status == "finished", res


def _run_gauge(app: CellConsole, h: float, s: float) -> None:
    _run(app, "gauge", {"h": h, "s": s})


def _samples(n: int, seed: int = 4) -> list[tuple[float, float]]:
    rng = np.random.default_rng(seed)
    return [(round(10.97 + 0.11 * a, 4), round(22.36 + 0.10 * b, 4))
            for a, b in rng.normal(size=(n, 2))]


async def _kpi_view(pilot: Any) -> tuple[SequencesScreen, KpiView]:
    app = pilot.app
    await until(pilot, lambda: app.control_known, what="control")
    await pilot.press("f3")
    await until(pilot, lambda: isinstance(app.screen, SequencesScreen)
                and len(app.screen.trees) == 2, timeout=20.0, what="the behaviours")
    screen = app.screen
    assert isinstance(screen, SequencesScreen)
    await pilot.press("v")                       # gauge is the first behaviour
    view = screen.query_one(KpiView)
    return screen, view


def _row(text: str, figure: str) -> list[str]:
    """The cells of one figure's row of the table on the screen."""
    for line in text.splitlines():
        inner = line.split("│")[-2] if line.count("│") >= 2 else line
        if inner.strip().startswith(figure + " "):
            return inner.strip()[len(figure):].split()
    raise AssertionError(f"no row {figure!r} in:\n{text}")


def _view_text(text: str) -> str:
    """The KPI view's lines of the screen joined by spaces (a wrapped note in one piece)."""
    return " ".join(line[LEFT_WIDTH:].strip("│ ") for line in text.splitlines()[1:-1])


def _expected(values: list[float], lsl: float, usl: float) -> tuple[str, str, str, str]:
    """µ, σ, Cp, Cpk by the textbook formulas (4.1, 4.2), as the view rounds them."""
    x = np.asarray(values)
    mu, sigma = x.mean(), x.std(ddof=1)
    cp, cpk = (usl - lsl) / (6 * sigma), min(usl - mu, mu - lsl) / (3 * sigma)
    return f"{mu:.3f}", f"{sigma:.3f}", f"{cp:.2f}", f"{cpk:.2f}"


def test_the_kpi_view_shows_table_4_4_and_follows_runs_that_end_elsewhere(
        tmp_path: Path) -> None:
    app = _app(tmp_path)
    samples = _samples(8)
    for h, s in samples[:6]:
        _run_gauge(app, h, s)

    async def go() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            screen, view = await _kpi_view(pilot)
            await until(pilot, lambda: view.report is not None, timeout=10, what="the report")
            text = screen_text(app)
            lines = text.splitlines()
            assert len(lines) == 24 and max(len(line) for line in lines) <= 80
            assert "KPIs · gauge · last 40" in text and "6/6 finished" in text, text
            # in assembly order (the gauge measures heat shield, screw, bulb holder)
            assert _row(text, "n") == ["6", "6", "6"]
            assert _row(text, "LSL") == ["10.5", "21.8", "/"]
            assert _row(text, "USL") == ["11.5", "22.8", "/"]
            assert _row(text, "target") == ["11", "22.3", "/"]
            assert _row(text, "success %") == ["100.00"] * 3
            mu, sigma, cp, cpk = _expected([h for h, _ in samples[:6]], 10.5, 11.5)
            assert _row(text, "µ")[::2] == [mu, "n/a"] and _row(text, "σ")[0] == sigma
            assert _row(text, "Cp")[::2] == [cp, "n/a"] and _row(text, "Cpk")[0] == cpk
            verdict = "yes" if float(cpk) >= 1.33 else "NO"
            assert _row(text, "Cpk≥1.33")[::2] == [verdict, "n/a"]
            assert "n/a OK/NOK KPIs: success rate only" in text
            # the histogram of the first measured KPI, with the limits on its axis
            assert "heat_shield_height [mm]: █" in text
            axis = next(line for line in lines if "└" in line)
            assert axis.index("L") < axis.index("T") < axis.index("U"), axis
            footer = lines[-1]
            for hint in ("v Runs", "+ N+10", "- N-10", "n KPI", "^q Quit"):
                assert hint in footer, footer

            # a run ended by the engine elsewhere (another thread, not this console)
            h, s = samples[6]
            await asyncio.to_thread(_run_gauge, app, h, s)
            await until(pilot, lambda: _row(screen_text(app), "n") == ["7", "7", "7"],
                        timeout=5, what="the 7th run in the view")
            mu, sigma, cp, cpk = _expected([h for h, _ in samples[:7]], 10.5, 11.5)
            text = screen_text(app)
            assert _row(text, "µ")[0] == mu and _row(text, "Cpk")[0] == cpk, text
            assert "7/7 finished" in text

            # one ended by `cell run` in another process, its screw height out of limits
            h, s = samples[7][0], 22.9
            proc = await asyncio.to_thread(
                subprocess.run, [str(CELL), "run", "gauge", "--cell", "fake", "--home",
                                 str(app.ctx.workspace.root), "--param", f"h={h}",
                                 "--param", f"s={s}"], capture_output=True, text=True,
                timeout=120)
            assert proc.returncode != 0          # NOK: it ends in its failed outcome
            # no key press: the view follows the store
            await until(pilot, lambda: _row(screen_text(app), "n") == ["8", "8", "7"],
                        timeout=5, what="the run of `cell run` in the view")
            text = screen_text(app)
            assert "7/8 finished" in text, text
            assert _row(text, "success %") == ["100.00", "87.50", "100.00"]
            same = kpi_report(app.ctx.store, behaviour="gauge", last=40)
            assert same.rate.runs == 8 and same.rate.finished == 7  # what the CLI reports

    run(go())


def test_the_number_of_runs_is_set_with_plus_and_minus(tmp_path: Path) -> None:
    app = _app(tmp_path)
    samples = _samples(12, seed=9)
    for h, s in samples:
        _run_gauge(app, h, s)

    async def go() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            screen, view = await _kpi_view(pilot)
            await until(pilot, lambda: view.report is not None, timeout=10, what="the report")
            assert _row(screen_text(app), "n")[0] == "12"
            for _ in range(3):
                await pilot.press("minus")           # 40 -> 30 -> 20 -> 10
            await until(pilot, lambda: "last 10" in screen_text(app)
                        and _row(screen_text(app), "n")[0] == "10", what="the last 10 runs")
            mu, _, _, cpk = _expected([h for h, _ in samples[-10:]], 10.5, 11.5)
            text = screen_text(app)
            assert _row(text, "µ")[0] == mu and _row(text, "Cpk")[0] == cpk, text
            await pilot.press("minus")               # 10 -> 5
            await until(pilot, lambda: _row(screen_text(app), "n")[0] == "5",
                        what="the last 5 runs")
            await pilot.press("plus")                # 5 -> 10
            await until(pilot, lambda: _row(screen_text(app), "n")[0] == "10",
                        what="the last 10 runs again")
            # n: the screw's histogram; v: back to the state machine
            await pilot.press("n")
            await until(pilot, lambda: "screw_height [mm]: █" in screen_text(app),
                        what="the screw's histogram")
            await pilot.press("v")
            await until(pilot, lambda: "State machine" in screen_text(app), what="run view")
            assert not view.display and "v KPIs" in screen_text(app).splitlines()[-1]

    run(go())


def test_a_behaviour_without_spread_says_why_cp_is_na_and_a_run_in_progress_is_not_counted(
        tmp_path: Path) -> None:
    app = _app(tmp_path)
    for _ in range(3):
        _run_gauge(app, 11.0, 22.3)              # the same values every run: sigma = 0

    async def go() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            screen, view = await _kpi_view(pilot)
            await until(pilot, lambda: view.report is not None, timeout=10, what="the report")
            text = screen_text(app)
            assert _row(text, "Cp") == ["n/a"] * 3 and _row(text, "Cpk≥1.33") == ["n/a"] * 3
            assert ("n/a heat_shield_height, screw_height: sigma = 0: all 3 values are equal "
                    "(no spread to estimate)") in _view_text(text), text
            # the other behaviour: none of its runs ended yet
            await pilot.press("down")
            await until(pilot, lambda: "KPIs · idle" in screen_text(app), what="idle")
            await until(pilot, lambda: "no ended run of idle yet" in screen_text(app),
                        what="no runs of idle")

    run(go())


def test_the_view_reads_the_journals_again_only_when_its_selection_changed(
        tmp_path: Path) -> None:
    """Another behaviour's run changes the store, not the gauge's selection of ended runs:
    the view looks at the runs' index and keeps its report; a gauge run makes a new one."""
    app = _app(tmp_path)
    _run_gauge(app, 11.0, 22.3)
    _run_gauge(app, 11.1, 22.4)

    async def go() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            screen, view = await _kpi_view(pilot)
            await until(pilot, lambda: view.report is not None, timeout=10, what="the report")
            first = view.report
            stamp = app.store_stamp
            await asyncio.to_thread(_run, app, "idle", {})
            await until(pilot, lambda: app.store_stamp != stamp, what="the change told")
            await pilot.pause(0.3)
            await app.workers.wait_for_complete()
            assert view.report is first
            await asyncio.to_thread(_run_gauge, app, 11.2, 22.5)
            await until(pilot, lambda: view.report is not None and view.report is not first
                        and view.report.rate.runs == 3, what="the new report")

    run(go())


def test_the_table_grows_when_the_report_arrives_after_reading(tmp_path: Path) -> None:
    """In the real console the journals are read after the view first draws "reading the
    runs…" (one line): the table must grow to its dozen rows when the report comes."""
    app = _app(tmp_path)
    _run_gauge(app, 11.0, 22.3)
    _run_gauge(app, 11.1, 22.4)

    async def go() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            screen, view = await _kpi_view(pilot)
            await until(pilot, lambda: view.report is not None, timeout=10, what="the report")
            table = view.query_one(KpiTable)
            report = table.report
            table.report = None                       # as while the journals are read
            await pilot.pause(0.2)
            assert table.size.height == 1, table.size
            table.report = report
            await pilot.pause(0.2)
            text = screen_text(app)
            assert _row(text, "Cpk")[2] == "n/a" and _row(text, "n") == ["2", "2", "2"], text

    run(go())
