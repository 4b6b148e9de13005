"""Typed client proxies of the device ports: each method of a port Protocol is one request.

Every proxy has exactly the methods of its port (:mod:`engine.ports`), with the port's types,
and nothing else: there is no catch-all, so mypy checks ``arm: Arm = RemoteArm(...)`` for real
and a name that is not on the port fails here, before anything is sent. Device errors raised in
the server are raised here (the same classes, the same messages); a
:class:`~engine.ports.Motion` comes back as a :class:`RemoteMotion` whose ``status`` is read
from the server. Data members of a port (``Arm.joint_names``, ``Hexapod.name``) came with the
server's hello.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from numpy.typing import ArrayLike

from ..clock import check_seconds
from ..errors import DeviceError
from ..events import WristEvent, WristInput
from ..ports import (
    ArmState,
    FloatArray,
    GripperState,
    HexapodState,
    MotionStatus,
    RailState,
    ScrewdriverState,
    ScrewProgram,
    TableState,
    ToolChangerState,
)
from .link import Link
from .wire import MotionRef

if TYPE_CHECKING:
    from skills import DMP, CartesianDMP

    from ..ports import (
        Arm,
        Clock,
        ComponentFrames,
        Gripper,
        Hexapod,
        Motion,
        Rail,
        RotaryTable,
        Screwdriver,
        ToolChanger,
        WristInputs,
    )


class RemoteMotion:
    """A motion running in the server (:class:`~engine.ports.Motion`)."""

    def __init__(self, link: Link, mid: int) -> None:
        self._link = link
        self.id = mid

    def _read(self) -> tuple[MotionStatus, DeviceError | None, float]:
        status, error, progress = self._link.request("motion", self.id)
        return MotionStatus(status), error, float(progress)

    @property
    def status(self) -> MotionStatus:
        return self._read()[0]

    @property
    def error(self) -> DeviceError | None:
        return self._read()[1]

    @property
    def progress(self) -> float:
        return self._read()[2]

    def cancel(self) -> None:
        self._link.request("cancel", self.id)

    def __repr__(self) -> str:
        return f"RemoteMotion({self.id})"


class RemoteClock:
    """The server's cell clock; ``sleep`` returns once that much cell time has passed there.

    ``realtime`` is True when the server lets time pass by itself (the console must then not
    advance it).
    """

    def __init__(self, link: Link, realtime: bool) -> None:
        self._link = link
        self.realtime = realtime

    def now(self) -> float:
        return float(self._link.request("now"))

    def sleep(self, seconds: float) -> None:
        value = check_seconds(seconds)
        self._link.request("sleep", value, wait=value)


class RemoteDevice:
    """A device of the served cell, reached by its ``path`` (see :mod:`engine.remote.offer`)."""

    def __init__(self, link: Link, path: str) -> None:
        self._link = link
        self._path = path

    def _call(self, method: str, *args: Any, **kwargs: Any) -> Any:
        return self._link.call(self._path, method, args, kwargs)

    def _motion(self, method: str, *args: Any, **kwargs: Any) -> RemoteMotion:
        ref: MotionRef = self._link.call(self._path, method, args, kwargs)
        return RemoteMotion(self._link, ref.id)

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self._path!r})"


class RemoteArm(RemoteDevice):
    """:class:`~engine.ports.Arm` of the served cell."""

    def __init__(self, link: Link, path: str, joint_names: tuple[str, ...]) -> None:
        super().__init__(link, path)
        self.joint_names: tuple[str, ...] = tuple(joint_names)

    def state(self) -> ArmState:
        return self._call("state")

    def follow_joint_trajectory(self, t: ArrayLike, q: ArrayLike) -> RemoteMotion:
        return self._motion("follow_joint_trajectory", t, q)

    def follow_cartesian_trajectory(self, t: ArrayLike, poses: ArrayLike) -> RemoteMotion:
        return self._motion("follow_cartesian_trajectory", t, poses)

    def play(self, primitive: DMP | CartesianDMP, dt: float = 0.001) -> RemoteMotion:
        return self._motion("play", primitive, dt)

    def set_gravity_compensation(self, on: bool) -> None:
        self._call("set_gravity_compensation", on)

    def guide_joint(self, dq: ArrayLike) -> None:
        self._call("guide_joint", dq)

    def guide_cartesian(self, twist: ArrayLike) -> None:
        self._call("guide_cartesian", twist)

    def stop(self) -> None:
        self._call("stop")

    def reset_protective_stop(self) -> None:
        self._call("reset_protective_stop")


class RemoteToolChanger(RemoteDevice):
    """:class:`~engine.ports.ToolChanger` of the served cell."""

    def state(self) -> ToolChangerState:
        return self._call("state")

    def set_air(self, on: bool) -> None:
        self._call("set_air", on)

    def lock(self) -> None:
        self._call("lock")

    def unlock(self) -> None:
        self._call("unlock")


class RemoteGripper(RemoteDevice):
    """:class:`~engine.ports.Gripper` of the served cell."""

    def state(self) -> GripperState:
        return self._call("state")

    def open(self, width: float | None = None) -> RemoteMotion:
        return self._motion("open", width)

    def close(self, force: float = 20.0) -> RemoteMotion:
        return self._motion("close", force)

    def exchange_fingertips(self, fingertips: str) -> RemoteMotion:
        return self._motion("exchange_fingertips", fingertips)


class RemoteScrewdriver(RemoteDevice):
    """:class:`~engine.ports.Screwdriver` of the served cell."""

    def state(self) -> ScrewdriverState:
        return self._call("state")

    def run(self, program: ScrewProgram) -> RemoteMotion:
        return self._motion("run", program)


class RemoteHexapod(RemoteDevice):
    """:class:`~engine.ports.Hexapod` of the served cell."""

    def __init__(self, link: Link, path: str, name: str) -> None:
        super().__init__(link, path)
        self.name: str = name

    def state(self) -> HexapodState:
        return self._call("state")

    def release_brakes(self) -> None:
        self._call("release_brakes")

    def engage_brakes(self) -> None:
        self._call("engage_brakes")


class RemoteRail(RemoteDevice):
    """:class:`~engine.ports.Rail` of the served cell."""

    def state(self) -> RailState:
        return self._call("state")

    def release_brakes(self) -> None:
        self._call("release_brakes")

    def engage_brakes(self) -> None:
        self._call("engage_brakes")


class RemoteTable(RemoteDevice):
    """:class:`~engine.ports.RotaryTable` of the served cell."""

    def state(self) -> TableState:
        return self._call("state")

    def retract_plungers(self) -> None:
        self._call("retract_plungers")

    def engage_plungers(self) -> None:
        self._call("engage_plungers")


class RemoteWrist(RemoteDevice):
    """:class:`~engine.ports.WristInputs` of the served cell; ``poll`` returns the presses
    since this client's last poll (the server keeps a cursor per client, so several clients
    each see every press)."""

    def poll(self) -> list[WristEvent]:
        return list(self._call("poll"))

    def leds(self) -> dict[WristInput, bool]:
        return dict(self._call("leds"))

    def set_led(self, which: WristInput, on: bool) -> None:
        self._call("set_led", which, on)


class RemoteFrames(RemoteDevice):
    """:class:`~engine.ports.ComponentFrames` of the served cell."""

    def names(self) -> list[str]:
        return list(self._call("names"))

    def get(self, name: str) -> FloatArray:
        return self._call("get", name)

    def set(self, name: str, pose: ArrayLike) -> None:
        self._call("set", name, pose)


if TYPE_CHECKING:   # mypy proves that every proxy implements its port
    def _conforms(arm: RemoteArm, tc: RemoteToolChanger, gripper: RemoteGripper,
                  screwdriver: RemoteScrewdriver, hexapod: RemoteHexapod, rail: RemoteRail,
                  table: RemoteTable, wrist: RemoteWrist, frames: RemoteFrames,
                  clock: RemoteClock, motion: RemoteMotion
                  ) -> tuple[Arm, ToolChanger, Gripper, Screwdriver, Hexapod, Rail, RotaryTable,
                             WristInputs, ComponentFrames, Clock, Motion]:
        return (arm, tc, gripper, screwdriver, hexapod, rail, table, wrist, frames, clock,
                motion)
