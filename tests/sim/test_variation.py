"""The simulated cell's variation model (issue 15, thesis 4.1.3): tolerances that act on the
assembly, one seed per run, every source switchable, NOK with a reason on a failed insertion."""

from __future__ import annotations

import copy
import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from engine.behaviours.examples import install_examples
from engine.behaviours.executor import Executor, RunOptions
from engine.behaviours.format import load_tree
from engine.behaviours.journal import read_journal
from engine.errors import BadInput
from engine.kpi import run_samples
from engine.store import SkillStore
from sim.cell import SimCell, make_sim_cell
from sim.cell.config import parse_config
from sim.cell.poses import transform_from_euler, translation
from sim.cell.variation import (
    DEFAULT_VARIATION,
    SOURCES,
    draw_run_variation,
    parse_variation,
    seated_reading,
)

LIMITS = parse_variation(copy.deepcopy(DEFAULT_VARIATION)).insertion
#: A tool frame pointing down (z into the housing) 11 mm above a datum at z = 0.9 m.
TOOL = transform_from_euler([0.5, 0.2, 0.911, math.pi, 0.0, 0.0])
DATUM = transform_from_euler([0.5, 0.25, 0.9, math.pi, 0.0, 0.0])


def _variation(on: set[str] | frozenset[str]) -> dict[str, Any]:
    doc = copy.deepcopy(DEFAULT_VARIATION)
    for s in SOURCES:
        doc[s]["enabled"] = s in on
    return doc


def _reading(delta: np.ndarray, kind: str = "gripper", part2tool: np.ndarray | None = None,
             **kw: float) -> Any:
    args = {"slip": 0.0, "dimension": 0.0, "screw_depth": 0.0, "noise": 0.0, **kw}
    return seated_reading("heat_shield", kind, TOOL, DATUM, delta,  # type: ignore[arg-type]
                          np.eye(4) if part2tool is None else part2tool, limits=LIMITS,
                          **args)


# ------------------------------------------------------------------ the insertion model
def test_the_nominal_assembly_reads_the_flange_geometry() -> None:
    r = _reading(np.eye(4))
    assert r.seated and r.reason == ""
    assert r.height == pytest.approx(0.011, abs=1e-12)


def test_a_housing_displaced_across_beyond_the_capture_is_nok_with_a_reason() -> None:
    r = _reading(translation([0.0012, 0.0, 0.0]))
    assert not r.seated
    assert "missed the seat by 1.20 mm across (capture 1.00 mm)" in r.reason
    assert r.height == pytest.approx(0.011 + LIMITS.jam_height, abs=1e-9)   # on the chamfer
    inside = _reading(translation([0.0008, 0.0, 0.0]))
    assert inside.seated and inside.height == pytest.approx(0.011, abs=1e-9)


def test_a_lower_housing_within_the_clip_seats_the_part_and_beyond_it_is_nok() -> None:
    low = _reading(translation([0.0, 0.0, -0.0002]))           # 0.2 mm lower: clip engages
    assert low.seated and low.height == pytest.approx(0.011, abs=1e-9)    # on its stop
    lower = _reading(translation([0.0, 0.0, -0.0004]))
    assert not lower.seated and "0.40 mm short of its seat" in lower.reason
    assert lower.height == pytest.approx(0.0114, abs=1e-9)     # not engaged: stands proud


def test_a_higher_housing_is_taken_up_by_the_compliance_then_damages_the_part() -> None:
    high = _reading(translation([0.0, 0.0, 0.0003]))
    assert high.seated and high.height == pytest.approx(0.011, abs=1e-9)   # seated on the stop
    higher = _reading(translation([0.0, 0.0, 0.0006]))
    assert not higher.seated and "pressed 0.60 mm beyond its seat" in higher.reason


def test_grasp_offset_and_slip_leave_a_clipped_part_on_its_stop_dimension_and_noise_add(
        ) -> None:
    part = translation([0.0, 0.0, -0.0001])                     # held 0.1 mm short
    r = _reading(np.eye(4), part2tool=part, dimension=2e-5, noise=-1e-5)
    assert r.seated and r.height == pytest.approx(0.011 + 2e-5 - 1e-5, abs=1e-12)
    slipped = _reading(np.eye(4), slip=5e-5)
    assert slipped.seated and slipped.height == pytest.approx(0.011, abs=1e-12)
    short = _reading(np.eye(4), part2tool=part, slip=2.5e-4)    # 0.35 mm short: no snap
    assert not short.seated and short.height == pytest.approx(0.01135, abs=1e-12)


def test_heat_shield_mean_is_not_biased_high_by_a_one_sided_seating() -> None:
    """Regression (issue 15): seating proud-only turned a zero-mean axial error into
    max(0, -depth) and put the heat shield 0.03-0.04 mm above nominal on average. Seeded
    draws of the real magnitudes (axial grasp 0.04 mm, housing z 0.041 mm, slip |N(0, 0.02)|,
    part height 0.08 mm): the seated heights' mean is the nominal within its standard error,
    while the rectified error the old model added (independent reference: the mean of a
    folded normal) would have been 0.03 mm."""
    rng = np.random.default_rng(15)
    n = 4000
    z = rng.normal(0.0, math.hypot(4e-5, 4.1e-5), n)
    slip = np.abs(rng.normal(0.0, 2e-5, n))
    dim = rng.normal(0.0, 8e-5, n)
    heights = np.array([_reading(translation([0.0, 0.0, zi]), slip=si, dimension=di).height
                        for zi, si, di in zip(z, slip, dim, strict=True)])
    assert abs(heights.mean() - 0.011) < 4 * 8e-5 / math.sqrt(n)
    assert heights.std() == pytest.approx(8e-5, rel=0.05)   # the part dimensions alone
    short = slip - z                                        # > 0: released short of the seat
    assert np.mean(np.maximum(short, 0.0)) > 2.5e-5         # what the old model added


def test_a_screw_pulls_itself_in_and_misses_a_hole_beyond_its_own_capture() -> None:
    r = _reading(translation([0.0, 0.0, -0.0004]), kind="screwdriver", screw_depth=1e-5)
    assert r.seated and r.height == pytest.approx(0.011 - 1e-5, abs=1e-12)
    miss = _reading(translation([0.0006, 0.0, 0.0]), kind="screwdriver")
    assert not miss.seated and "capture 0.50 mm" in miss.reason


# ------------------------------------------------------------------ the configuration
@pytest.mark.parametrize(("edit", "message"), [
    (lambda d: d.update(wobble={}), "variation: unknown key(s) ['wobble']; expected some of"),
    (lambda d: d["placement"].update(position=[1e-5, -1.0, 0.0]),
     "variation.placement.position[1]: expected a number >= 0, got -1.0"),
    (lambda d: d["grasp"].update(enabled="yes"), "variation.grasp.enabled: expected true or "
                                                 "false, got 'yes'"),
    (lambda d: d["station"].update(sigma=0.1), "variation.station: unknown key(s) ['sigma']"),
])
def test_bad_variation_sections_fail_at_load_time_naming_the_key(edit: Any, message: str
                                                                 ) -> None:
    doc: dict[str, Any] = {"variation": {}}
    full = copy.deepcopy(DEFAULT_VARIATION)
    edit(full)
    doc["variation"] = full
    with pytest.raises(BadInput, match=re.escape(message)):
        parse_config(doc)


def test_a_partial_section_keeps_the_other_defaults() -> None:
    cfg = parse_config({"variation": {"station": {"enabled": False}}})
    assert cfg.section("variation")["station"] == {"enabled": False, "noise": 1.5e-5}
    assert cfg.section("variation")["placement"]["enabled"] is True


def test_the_housing_spread_matches_the_sum_of_its_sources() -> None:
    """Independent reference: the z offset of the housing's origin is the sum of three normal
    terms (placement, hexapod, calibration), so its variance is the sum of theirs."""
    cfg = parse_variation(_variation(set(SOURCES)))
    z = np.array([draw_run_variation(cfg, s).housing_delta[2, 3] for s in range(3000)])
    expected = math.sqrt(2e-5 ** 2 + 2e-5 ** 2 + 3e-5 ** 2)
    assert np.std(z) == pytest.approx(expected, rel=0.08)
    assert abs(np.mean(z)) < 4 * expected / math.sqrt(z.size)
    same = draw_run_variation(cfg, 11)
    assert np.array_equal(same.housing_delta, draw_run_variation(cfg, 11).housing_delta)
    off = parse_variation(_variation(set()))
    assert off.off and np.array_equal(draw_run_variation(off, 11).housing_delta, np.eye(4))


# ------------------------------------------------------------------ X07 in the simulation
@pytest.fixture(scope="module")
def ws(tmp_path_factory: pytest.TempPathFactory) -> Any:
    root = tmp_path_factory.mktemp("rate")
    cell = make_sim_cell(None, 0)
    store = SkillStore(root / "store")
    install_examples(root, store, cell)
    tree = load_tree(root / "behaviours" / "headlight_x07.yaml", root / "behaviours")
    yield root, store, cell, tree
    cell.close()


def _run_x07(ws: Any, seed: int, on: set[str] | frozenset[str] = frozenset(SOURCES)
             ) -> tuple[str, dict[str, dict[str, Any]], str]:
    _, store, cell, tree = ws
    assert isinstance(cell, SimCell)
    cell.use_variation(parse_variation(_variation(on)))
    cell.reseed(seed)
    res = Executor(tree, cell=cell, store=store,
                   options=RunOptions(autonomy="full", tick=0.05, seed=seed)).run()
    sample = run_samples(store.db)[-1]
    return res.outcome, {k["name"]: k for k in sample.kpis}, sample.run_id


def test_same_seed_same_assembly_bit_for_bit_other_seeds_spread(ws: Any) -> None:
    outcome, a, run_a = _run_x07(ws, 7)
    assert outcome == "finished"
    _, b, run_b = _run_x07(ws, 8)
    _, again, run_again = _run_x07(ws, 7)
    for name in ("heat_shield_height", "screw_height"):
        assert again[name]["value"] == a[name]["value"]            # bit-identical
        assert b[name]["value"] != a[name]["value"]
        assert 10.0 < a[name]["value"] < 23.0
    store = ws[1]
    for run, seed in ((run_a, 7), (run_b, 8)):
        entries = read_journal(store.db, run)
        assert [e["seed"] for e in entries if e["kind"] == "run_started"] == [seed]
    drawn = [[e["data"]["housing_offset_mm"] for e in read_journal(store.db, r)
              if e.get("event") == "variation"] for r in (run_a, run_again)]
    assert drawn[0] and drawn[0] == drawn[1]


def test_with_every_source_off_the_kpis_are_the_nominal_geometry(ws: Any) -> None:
    _, kpis, _ = _run_x07(ws, 3, set())
    assert kpis["heat_shield_height"]["value"] == pytest.approx(11.0, abs=1e-3)
    assert kpis["screw_height"]["value"] == pytest.approx(22.3, abs=1e-3)
    _, again, _ = _run_x07(ws, 4, set())          # another seed: nothing to draw, same values
    assert again["heat_shield_height"]["value"] == kpis["heat_shield_height"]["value"]


@pytest.fixture(scope="module")
def nominal(ws: Any) -> dict[str, dict[str, Any]]:
    """The KPIs of seed 5 with every source off."""
    return _run_x07(ws, 5, set())[1]


#: Which KPI each source surely reaches through the assembly. The housing's displacement
#: (placement, hexapod repeatability, calibration) moves a seat and its datum alike; it shows
#: in a height only when it tilts the housing between a seat and a datum apart from it, which
#: a given seed need not do: checked on the housing itself. The grasp decides only whether a
#: part clips in; a clipped part sits on its stop, so it reaches no height.
REACHES: dict[str, set[str]] = {
    "placement": set(), "hexapod_repeatability": set(), "calibration": set(),
    "dimensions": {"heat_shield_height", "screw_height"}, "grasp": set(),
    "screw": {"screw_height"}, "station": {"heat_shield_height", "screw_height"}}


@pytest.mark.parametrize("source", SOURCES)
def test_each_source_alone_moves_what_it_reaches_and_off_nothing(
        ws: Any, nominal: dict[str, dict[str, Any]], source: str) -> None:
    """Seed 5 with only ``source`` on against seed 5 with every source off (the nominal
    geometry): the source's contribution is there when on and vanishes when off."""
    _, alone, _ = _run_x07(ws, 5, {source})
    moved = {n for n in ("heat_shield_height", "screw_height")
             if abs(alone[n]["value"] - nominal[n]["value"]) > 1e-6}
    assert REACHES[source] <= moved
    if source in ("calibration", "grasp"):
        assert "screw_height" not in moved      # a screw pulls itself in: no grasp, no shift
    if source == "grasp":                       # a clipped part sits on its stop
        assert moved == set()
    cell = ws[2]
    housing_moved = not np.allclose(cell.variation.housing_delta, np.eye(4), atol=1e-12)
    assert housing_moved == (source in ("placement", "calibration", "hexapod_repeatability"))
    assert nominal["heat_shield_height"]["value"] == pytest.approx(11.0, abs=1e-3)


def test_a_large_placement_error_makes_the_insertion_nok_and_the_run_fail(tmp_path: Path
                                                                          ) -> None:
    doc = _variation({"placement"})
    doc["placement"]["position"] = [5e-3, 5e-3, 0.0]     # 5 mm: far beyond the 1 mm chamfer
    with make_sim_cell({"variation": doc}, 0) as cell:    # its own cell: this run ends failed
        store = SkillStore(tmp_path / "store")
        install_examples(tmp_path, store, cell)
        tree = load_tree(tmp_path / "behaviours" / "headlight_x07.yaml",
                         tmp_path / "behaviours")
        cell.reseed(1)
        res = Executor(tree, cell=cell, store=store,
                       options=RunOptions(autonomy="full", tick=0.05, seed=1)).run()
    assert (res.status, res.outcome) == ("finished", "failed")    # the failure outcome
    kpi = [e for e in read_journal(store.db, res.run) if e["kind"] == "kpi"]
    assert kpi[0]["name"] == "lwr_drive_ok" and kpi[0]["ok"] is False
    assert "lwr_drive: missed the seat by" in kpi[0]["reason"]
    states = [e["state"] for e in read_journal(store.db, res.run)
              if e["kind"] == "transition"]
    assert "lwr_drive_nok" in states and "heat_shield_above" not in states


def test_the_default_cell_yaml_lists_every_source(tmp_path: Path) -> None:
    from sim.cell.config import config_yaml

    text = config_yaml()
    assert "variation:" in text
    for s in SOURCES:
        assert f"{s}:" in text


# ------------------------------------------------------------------ one calibration error
def test_an_old_cell_yaml_with_calibration_pose_noise_loads_as_the_frames_error() -> None:
    """``calibration.pose_noise`` (older cell.yaml) is read as variation.calibration.frames,
    the one source of calibration error: the same cell as the new key, frames off the
    couplings by that 1-sigma; both keys with different values fail naming them."""
    old = parse_config({"calibration": {"pose_noise": 1e-3}})
    assert old.section("variation")["calibration"]["frames"] == 1e-3
    assert "calibration" not in old.to_dict()                  # written back in the new form
    assert parse_config({"calibration": None}).section("variation")["calibration"][
        "frames"] == 0.0
    with pytest.raises(BadInput, match=re.escape(
            "calibration.pose_noise: is the old name of variation.calibration.frames; both "
            "given (0.001 and 0.002)")):
        parse_config({"calibration": {"pose_noise": 1e-3},
                      "variation": {"calibration": {"frames": 2e-3}}})
    with pytest.raises(BadInput, match=re.escape("cell.yaml: calibration: expected "
                                                 "{pose_noise: m} (deprecated")):
        parse_config({"calibration": {"noise": 1e-3}})
    offsets = []
    for doc in ({"calibration": {"pose_noise": 1e-3}},
                {"variation": {"calibration": {"frames": 1e-3}}}):
        with make_sim_cell(doc, 3) as cell:
            offsets.append(np.array([cell.frames.get(c.name)[:3] - c.coupling[:3]
                                     for c in cell.components()]))
    assert np.array_equal(offsets[0], offsets[1])
    assert 3e-4 < np.std(offsets[0]) < 3e-3
    with make_sim_cell(None, 3) as cell:                        # the default: exact frames
        assert all(np.allclose(cell.frames.get(c.name)[:3], c.coupling[:3], rtol=0.0,
                               atol=1e-12) for c in cell.components())


def test_cell_yaml_reads_numbers_in_exponent_form(tmp_path: Path) -> None:
    """``position: 3e-5`` is a number (YAML 1.2, JSON, an operator), not the text YAML 1.1
    reads; a quoted one stays text and is refused as such."""
    from sim.cell.config import load_config

    path = tmp_path / "cell.yaml"
    path.write_text("variation:\n  station: {noise: 2e-5}\n  dimensions: {height: 1.5E-4}\n")
    variation = load_config(path).section("variation")
    assert variation["station"]["noise"] == 2e-5 and variation["dimensions"]["height"] == 1.5e-4
    path.write_text("variation:\n  station: {noise: '2e-5'}\n")
    with pytest.raises(BadInput, match="expected a number"):
        load_config(path)
