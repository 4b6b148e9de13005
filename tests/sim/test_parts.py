"""The part models of the simulated cell (sim.cell.parts): each owns its state, constraints,
motors and per-step checks; the registry has one entry per couplable component.

Model-level tests build the world, the scene and the parts themselves (no cell core) and step
the physics by hand; the others drive a whole cell through its ports.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
import pybullet as p
import pytest

from engine.errors import DeviceError, InterlockError
from engine.programs import approach, latch, move_linear, withdraw
from sim.cell import make_sim_cell, parse_config
from sim.cell.parts import (
    HexapodModel,
    PartRegistry,
    RailModel,
    StepInfo,
    TableModel,
    ToolModel,
    TrolleyModel,
    build_parts,
)
from sim.cell.parts.rail import DRAG_POSITION, END_STOP
from sim.cell.scene import Scene, build_scene
from sim.cell.world import BulletWorld
from sim.conventions import pose7_from_transform


@dataclass
class Bench:
    """A world with the default cell's bodies and their part models, nothing else."""

    world: BulletWorld
    scene: Scene
    parts: PartRegistry


@pytest.fixture()
def bench() -> Iterator[Bench]:
    cfg = parse_config(None)
    with BulletWorld(cfg.physics.time_step, cfg.physics.solver_iterations) as world:
        scene = build_scene(world, cfg)
        parts = build_parts(world, scene, cfg)
        parts.rail.set_position(parts.rail.hold)
        parts.table.set_angle(parts.table.hold)
        for h in parts.hexapods.values():
            h.engage()
        yield Bench(world, scene, parts)


def _push_carriage(b: Bench, force: float) -> None:
    """An external force [N] along the rail on the carriage, for the next step."""
    body, link, cid = b.scene.robot.body_id, b.scene.carriage_joint, b.world.client_id
    com = p.getLinkState(body, link, physicsClientId=cid)[0]
    p.applyExternalForce(body, link, list(force * b.scene.rail2world[:3, 0]), com,
                         p.WORLD_FRAME, physicsClientId=cid)


def test_a_braked_rail_holds_against_a_push_and_reports_a_drag(bench: Bench) -> None:
    """Half the brake force for 1 s: the brake motor holds the carriage within DRAG_POSITION
    and the rail's check passes; three times the brake force: it slips and the check says by
    how much, naming the rail."""
    rail = bench.parts.rail
    rail.configure_motor()
    step = StepInfo()
    for _ in range(100):
        _push_carriage(bench, 0.5 * rail.brake_force)
        bench.world.step()
        rail.measure()
        assert rail.check_after_step(step) is None
    assert abs(rail.measured - rail.hold) < 0.1 * DRAG_POSITION
    stop = None
    for _ in range(100):
        _push_carriage(bench, 3.0 * rail.brake_force)
        bench.world.step()
        rail.measure()
        stop = rail.check_after_step(step)
        if stop is not None:
            break
    assert stop is not None and stop.device == "rail"
    dragged = 1000.0 * (rail.measured - rail.hold)
    assert dragged > 1000.0 * DRAG_POSITION
    assert stop.reason == f"rail carriage dragged {dragged:.1f} mm with its brakes engaged"


def test_a_released_rail_stops_at_its_end_stops_only_while_pushed(bench: Bench) -> None:
    rail = bench.parts.rail
    rail.release()
    assert rail.free and not rail.fixed
    rail.set_position(rail.length - 0.5 * END_STOP)
    rail.measure()
    assert rail.check_after_step(StepInfo(moving=False)) is None
    stop = rail.check_after_step(StepInfo(moving=True))
    assert stop is not None and stop.device == "rail" and "end stop" in stop.reason
    assert stop.data == {"position": pytest.approx(rail.length - 0.5 * END_STOP)}
    rail.engage()
    assert rail.hold == pytest.approx(rail.length - 0.5 * END_STOP)


def test_a_released_plate_past_a_leg_limit_is_a_stop_and_a_braked_one_is_held(
        bench: Bench) -> None:
    h2 = bench.parts.hexapods["H2"]
    assert h2.brake_constraint is not None
    lifted = h2.plate2world()
    lifted[2, 3] += 0.1                                   # far past the longest leg
    step = StepInfo(moving=True)
    h2.release()
    assert h2.brake_constraint is None and h2.free
    bench.world.set_base_pose(h2.bodies.plate, pose7_from_transform(lifted))
    stop = h2.check_after_step(step)
    assert stop is not None and stop.device == "H2"
    assert stop.reason.startswith("H2: leg") and stop.data["margin"] < 0.0
    assert h2.n_full_checks == 1
    h2.engage()                                           # braked: held, not checked
    assert h2.brake_constraint is not None and h2.check_after_step(step) is None
    legs, margin = h2.margin()
    assert margin < 0.0 and legs.max() > h2.geometry.leg_length[1]


def test_the_leg_check_records_legs_and_reuses_its_bound(bench: Bench) -> None:
    """A small plate motion passes on the bound (no full evaluation) and is recorded every
    LEG_RECORD_EVERY steps only."""
    from sim.cell.parts.hexapod import LEG_RECORD_EVERY
    from sim.cell.recording import Telemetry

    h1 = bench.parts.hexapods["H1"]
    h1.release()
    tel = Telemetry()
    step = StepInfo(time=0.01, n_steps=1, moving=True, telemetry=tel)
    assert h1.check_after_step(step) is None and h1.n_full_checks == 1
    for n in range(2, 2 + 2 * LEG_RECORD_EVERY):
        step.n_steps, step.time = n, 0.01 * n
        assert h1.check_after_step(step) is None
    assert h1.n_full_checks == 1                          # the plate did not move
    assert len(tel.legs["H1"]) == 1 + 2 and tel.min_margin["H1"] > 0.0


def test_the_table_engages_at_an_index_and_after_a_stop_only_at_one(bench: Bench) -> None:
    table = bench.parts.table
    index = table.indices[1]
    table.release()
    table.set_angle(index + 0.5 * table.index_tolerance)
    table.engage()                                        # the plunger centres the top
    assert table.angle() == pytest.approx(index, abs=1e-12) and table.hold == table.angle()
    table.release()
    table.set_angle(index + 0.5 * table.index_tolerance)
    table.engage_safe()                                   # at an index: engages, no centring
    assert table.engaged and table.hold == pytest.approx(index + 0.5 * table.index_tolerance)
    table.release()
    table.set_angle(index + 0.3)
    table.engage_safe()                                   # between indices: stays free
    assert not table.engaged and table.state().index is None


def test_the_registry_has_one_entry_per_couplable_component() -> None:
    with make_sim_cell(seed=0) as cell:
        parts = cell.parts
        couplable = [c for c in cell.components()
                     if c.kind not in ("rack_slot", "fingertip_station")]
        assert list(parts) == [c.name for c in couplable]     # the order lock() searches
        assert len(parts) == len(couplable) == 1 + 1 + 3 + 2 + 2
        for comp in couplable:
            part = parts[comp.name]
            assert part.kind == comp.kind
            np.testing.assert_allclose(part.coupling_pose(), comp.coupling, atol=1e-12)
        assert isinstance(parts["rail_anchor"], RailModel) and parts.rail is parts["rail_anchor"]
        assert isinstance(parts["table_handle"], TableModel)
        assert all(isinstance(parts[n], HexapodModel) for n in ("H1", "H2", "H3"))
        assert all(isinstance(parts[n], ToolModel) for n in ("gripper", "screwdriver"))
        assert all(isinstance(t, TrolleyModel) and t.fixed for t in parts.trolleys.values())
        assert parts.braked == (parts.rail, parts.table, *parts.hexapods.values())
        with pytest.raises(KeyError):
            parts["slot_gripper"]


def _latch_onto(cell, name: str) -> None:  # type: ignore[no-untyped-def]
    comp = next(c for c in cell.components() if c.name == name)
    approach(cell, comp.coupling, 0.08, f"approach {name}")
    latch(cell, name)


def test_a_tool_is_detached_only_in_its_slot() -> None:
    with make_sim_cell(seed=0) as cell:
        rack, latch_ = cell.parts.rack, cell.parts.latch
        tool = cell.parts["gripper"]
        assert isinstance(tool, ToolModel) and tool.docked
        _latch_onto(cell, "gripper")
        assert rack.mounted is tool and not tool.docked and latch_.constraint is None
        assert tool not in cell.parts.couplable()
        withdraw(cell, 0.05)
        offset = tool.dock_offset(latch_.tolerance)
        assert offset.target == "slot_gripper" and not offset.within
        assert offset.distance == pytest.approx(0.05, abs=1e-3)
        with pytest.raises(InterlockError, match="docked in its rack slot"):
            cell.tool_changer.unlock()
        assert cell.tool_changer.state().attached == "gripper" and rack.mounted is tool
        slot = next(c for c in cell.components() if c.name == "slot_gripper").coupling
        move_linear(cell, slot, "back into the slot", speed=0.05)
        assert tool.dock_offset(latch_.tolerance).within
        cell.tool_changer.unlock()
        assert tool.docked and rack.mounted is None and latch_.part is None
        np.testing.assert_allclose(tool.coupling_pose(), slot, atol=1e-9)


def test_the_latch_constraint_lives_while_latched_onto_a_passive_part() -> None:
    with make_sim_cell(seed=0) as cell:
        latch_ = cell.parts.latch
        _latch_onto(cell, "rail_anchor")
        assert latch_.part is cell.parts.rail and latch_.constraint is not None
        assert not latch_.dynamic
        cell.rail.release_brakes()
        assert latch_.dynamic and cell.status()["mode"] == "dynamic"
        with pytest.raises(InterlockError, match="unlatched only while its carriage brakes"):
            cell.tool_changer.unlock()
        cell.rail.engage_brakes()
        cell.tool_changer.unlock()
        assert latch_.part is None and latch_.constraint is None and not latch_.locked


def test_a_lift_past_the_legs_is_a_protective_stop_with_the_margin() -> None:
    with make_sim_cell(seed=0) as cell:
        _latch_onto(cell, "H2")
        cell.hexapods["H2"].release_brakes()
        cell.drain_events()
        goal = cell.arm.state().tool_pose
        goal[2] += 0.2
        with pytest.raises(DeviceError):
            move_linear(cell, goal, "lift", speed=0.1)
        stops = [e for e in cell.drain_events() if e.kind == "protective_stop"]
        assert len(stops) == 1 and stops[0].device == "H2" and stops[0].data["margin"] < 0.0
        assert cell.arm.state().protective_stop == stops[0].message
        assert cell.parts.hexapods["H2"].engaged and cell.hexapods["H2"].state().brakes_engaged
