"""The cell server offers the port and capability Protocols and nothing else: an allow-list
derived from ``engine.ports`` and ``engine.capabilities``, checked through the real socket with a
raw client that sends what the typed client never would."""

from __future__ import annotations

import inspect
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from _remote_harness import Served, fake, serve

import engine.capabilities as capabilities
from engine.capabilities import HexapodPlanner
from engine.ports import Arm, ArmState, Cell, ComponentFrames, Hexapod, WristInputs
from engine.remote import CARRIED, NotOffered
from engine.remote.client import MIXINS
from engine.remote.devices import RemoteArm, RemoteFrames, RemoteHexapod, RemoteWrist
from engine.remote.offer import NOT_CARRIED, cell_layout, members_of
from engine.remote.wire import NO_ID, MotionRef


@pytest.fixture
def served(tmp_path: Path) -> Iterator[Served]:
    s = serve(tmp_path, mode="lockstep")
    yield s
    s.server.stop()


def _refused(reply: tuple[str, object], *fragments: str) -> str:
    status, error = reply
    assert status == "err" and isinstance(error, NotOffered), reply
    message = str(error)
    assert "\n" not in message
    for f in fragments:
        assert f in message, message
    return message


def test_a_method_that_is_not_on_the_port_is_refused_with_what_is_offered(served: Served
                                                                           ) -> None:
    raw = served.raw()
    try:
        message = _refused(raw.call("arm", "core"), "the cell server does not offer arm.core",
                           "arm offers: state, follow_joint_trajectory")
        assert set(message.split("arm offers: ")[1].split(", ")) == set(members_of(Arm).methods)
        _refused(raw.call("arm", "__class__"), "does not offer arm.__class__")
        _refused(raw.call("arm", "_w"), "does not offer arm._w")          # private
        _refused(raw.call("", "_w"), "does not offer cell._w")
        _refused(raw.call("", "press", "button_a"), "cell.press")  # the fake's, not the port's
        _refused(raw.call("", "snapshot", "x.png"), "cell.snapshot")   # the fake cannot draw
        _refused(raw.call("", "close"), "cell.close")          # never the served cell's close
    finally:
        raw.close()


def test_a_device_that_is_not_on_the_port_is_refused(served: Served) -> None:
    raw = served.raw()
    try:
        _refused(raw.call("core", "advance", 1.0), "does not offer core.advance",
                 "no device 'core'", "its devices are: cell, arm, tool_changer")
        _refused(raw.call("hexapods", "keys"), "no device 'hexapods'")
        _refused(raw.call("hexapods/H9", "state"), "no device 'hexapods/H9'")
        _refused(raw.call("arm/_w", "sync"), "no device 'arm/_w'")
    finally:
        raw.close()


def test_an_attribute_of_a_returned_value_is_not_reachable(served: Served) -> None:
    raw = served.raw()
    try:
        status, state = raw.call("arm", "state")
        assert status == "ok" and isinstance(state, ArmState)   # a copy, not the device
        _refused(raw.call("arm/state", "q"), "no device 'arm/state'")
        q0 = np.asarray(state.q)
        status, ref = raw.call("arm", "follow_joint_trajectory", [0.0, 1.0], [q0, q0 + 0.01])
        assert status == "ok" and isinstance(ref, MotionRef)   # a reference, not the motion
        _refused(raw.call(f"motions/{ref.id}", "cancel"), "no device")
        _refused(raw.call("", "components/0"), "cell.components/0")
    finally:
        raw.close()


def test_arguments_must_fit_the_protocols_signature(served: Served) -> None:
    raw = served.raw()
    try:
        _refused(raw.call("arm", "state", 1), "arm.state takes ()",
                 "too many positional arguments")
        _refused(raw.call("arm", "guide_joint"), "arm.guide_joint takes (dq)",
                 "missing a required argument: 'dq'")
        _refused(raw.call("rail", "release_brakes", now=True), "unexpected keyword")
        assert raw.call("", "inject_fault", "collision")[0] == "ok"   # defaults left out
        _refused(raw.call("", "inject_fault", "lock_fails", colour="red"),
                 "cell.inject_fault takes (kind, device='', *, count=1)",
                 "unexpected keyword argument 'colour'")
        assert raw.call("", "inject_fault", "lock_fails", count=2)[0] == "ok"
    finally:
        raw.close()


def test_unknown_requests_and_malformed_messages_are_refused_and_the_link_survives(
        served: Served) -> None:
    raw = served.raw()
    try:
        _, status, error = raw.ask("get", "arm/core")        # the old attribute read
        assert status == "err" and isinstance(error, NotOffered)
        assert "does not know the request 'get'" in str(error)
        raw.send("not a request")
        rid, status, error = raw.receive()
        assert (rid, status) == (NO_ID, "err") and isinstance(error, NotOffered)
        _, status, error = raw.ask("call", "arm")            # too few parts
        assert status == "err" and "Expected a call (path, method, args, kwargs)" in str(error)
        _, status, now = raw.ask("now")                       # still answered
        assert status == "ok" and isinstance(now, float)
        assert served.server.stats()["refused"] >= 3
    finally:
        raw.close()


def test_every_reply_carries_its_requests_id_in_order(served: Served) -> None:
    raw = served.raw()
    try:
        for rid in (7, 8, 9):                     # pipelined: no reply read in between
            raw.send((rid, "call", ("arm", "state", (), {})))
        replies = [raw.receive() for _ in range(3)]
        assert [r[0] for r in replies] == [7, 8, 9]
        assert all(r[1] == "ok" and isinstance(r[2], ArmState) for r in replies)
    finally:
        raw.close()


def test_the_table_is_derived_from_the_protocols(served: Served) -> None:
    with served.client() as remote:
        offers = remote.offers
    layout = cell_layout()
    assert set(layout.devices) == {"arm", "tool_changer", "gripper", "screwdriver", "rail",
                                   "table", "wrist", "frames"}
    assert layout.families == {"hexapods": Hexapod} and layout.data == ("name",)
    for name, port in layout.devices.items():
        assert set(offers[name]) == set(members_of(port).methods), name
    for h in fake(served).hexapods:
        assert set(offers[f"hexapods/{h}"]) == set(members_of(Hexapod).methods)
    own = set(members_of(Cell).methods) | {"read"}
    # + the fake's capabilities: it takes faults and plans its hexapods
    assert set(offers[""]) == own | {"inject_fault"} | set(members_of(HexapodPlanner).methods)
    assert members_of(Arm).attributes == ("joint_names",)
    assert members_of(Hexapod).attributes == ("name",)


@pytest.mark.parametrize(("proxy", "port"), [(RemoteArm, Arm), (RemoteHexapod, Hexapod),
                                             (RemoteWrist, WristInputs),
                                             (RemoteFrames, ComponentFrames)])
def test_each_proxy_has_exactly_its_ports_methods_and_signatures(proxy: type, port: type
                                                                 ) -> None:
    mine = {n: inspect.signature(f) for n, f in vars(proxy).items()
            if inspect.isfunction(f) and not n.startswith("_")}
    theirs = members_of(port).methods
    assert set(mine) == set(theirs)
    for name, sig in theirs.items():
        assert list(mine[name].parameters) == list(sig.parameters), name


def test_every_capability_is_carried_or_the_clients_own() -> None:
    found = {obj.__name__ for _, obj in inspect.getmembers(capabilities, inspect.isclass)
             if obj.__module__ == capabilities.__name__ and getattr(obj, "_is_protocol", False)}
    assert found == {p.__name__ for p in CARRIED} | set(NOT_CARRIED), (
        "a new capability needs a mixin in engine.remote.client.MIXINS (or a reason not to "
        "be carried in engine.remote.offer.NOT_CARRIED)")
    assert not {p.__name__ for p in CARRIED} & set(NOT_CARRIED)
    assert set(MIXINS) == {p.__name__ for p in CARRIED}
    for protocol in CARRIED:
        mixin = MIXINS[protocol.__name__]
        assert set(members_of(protocol).methods) == {
            n for n, f in vars(mixin).items() if inspect.isfunction(f) and n[0] != "_"}
