"""Optional capabilities of a cell, beyond the production ports of :mod:`engine.ports`.

A real cell offers the ports and nothing else. A simulation or a test double can do more: draw
itself, take injected faults, save and restore its mechanical state, read every device in one
go. Each such capability is its own small Protocol, discovered with ``isinstance`` (never with
``hasattr``/``getattr`` on a name): code that needs one asks

>>> if isinstance(cell, Renderer):                                  # doctest: +SKIP
...     cell.snapshot(path, width=160, height=120)

The cell server (:mod:`engine.remote`) tells its clients which capabilities the served cell
has, and the client offers exactly those, so ``isinstance`` gives the same answer through the
wire as it does in the server's process (:data:`engine.remote.CARRIED` lists the ones the wire
carries; ``Closeable`` and ``CellReader`` a client has of its own: it closes its connections and
reads the whole cell in one request).

Every Protocol here is ``runtime_checkable``: ``isinstance`` checks that the members exist, not
their signatures; mypy checks the signatures.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import BadInput, excerpt
from .ports import FaultKind

if TYPE_CHECKING:
    from .reading import CellReading


@runtime_checkable
class FaultInjector(Protocol):
    """A cell that can be told to fail (tests and operator training; never a real cell)."""

    def inject_fault(self, kind: FaultKind, device: str = "", *, count: int = 1) -> None:
        """Make the next ``count`` matching actions of ``device`` ("" any) fail with ``kind``."""
        ...


@runtime_checkable
class Renderer(Protocol):
    """A cell that can draw a picture of itself."""

    def snapshot(self, path: str | Path, width: int = 320,
                 height: int = 240) -> dict[str, float]:
        """Render to the PNG file ``path``; returns timings [ms] and the size (``bytes``)."""
        ...


@runtime_checkable
class Persistable(Protocol):
    """A cell whose mechanical state (rail, table, plates, arm, latch, tools) can be saved as
    plain JSON and put back into a freshly built cell of the same configuration."""

    def sim_state(self) -> dict[str, Any]:
        """The state as plain JSON types."""
        ...

    def restore(self, state: dict[str, Any]) -> None:
        """Put this (fresh) cell into ``state``; raises :class:`~engine.errors.BadInput` when
        it is malformed."""
        ...


@runtime_checkable
class Closeable(Protocol):
    """A cell that holds resources (a physics client, an owner lock, a connection)."""

    def close(self) -> None:
        """Release them; the cell is unusable afterwards."""
        ...


@runtime_checkable
class CellReader(Protocol):
    """A cell that reads every device state in one go (a served cell: in one request)."""

    def read(self) -> CellReading:
        """The states of every device at one instant (see :func:`engine.reading.read_cell`)."""
        ...


# -- compose (issue 12): what the reconfiguration commands (`cell sim`, `cell init`) and the
# -- console's cell driver need of a cell beyond the ports (engine/operations/reconfigure.py).

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class MotionTelemetry:
    """What a cell measured while it stepped its full dynamics (thesis Fig. 2.5d, 3.4b/d).

    Attributes
    ----------
    t : ndarray, shape (K,)
        Cell time of each dynamic step [s].
    tau : ndarray, shape (K, n_joints)
        Joint torques applied at each step [N m].
    tau_limit : ndarray, shape (n_joints,)
        Datasheet torque limit of each joint [N m].
    rail : ndarray, shape (K,)
        Carriage position on the rail [m].
    table : ndarray, shape (K,)
        Rotary-table angle [rad].
    legs : mapping of str to ndarray, shape (L, 6)
        Leg lengths [m] of each hexapod whose top plate moved, sampled at ``leg_t[name]``.
    leg_t : mapping of str to ndarray, shape (L,)
        Cell times of those samples [s].
    leg_limits : mapping of str to (float, float)
        Shortest and longest leg length [m] of every hexapod.
    min_margin : mapping of str to float
        Smallest limit margin [m or rad] measured every step while a hexapod's plate moved.
    """

    t: FloatArray
    tau: FloatArray
    tau_limit: FloatArray
    rail: FloatArray
    table: FloatArray
    legs: Mapping[str, FloatArray] = field(default_factory=dict)
    leg_t: Mapping[str, FloatArray] = field(default_factory=dict)
    leg_limits: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    min_margin: Mapping[str, float] = field(default_factory=dict)


@runtime_checkable
class MotionRecorder(Protocol):
    """A cell that records its dynamic steps (:class:`MotionTelemetry`)."""

    def start_recording(self) -> None:
        """Start a fresh recording (forgetting one in progress)."""
        ...

    def stop_recording(self) -> MotionTelemetry | None:
        """Stop recording; what was recorded (None when no recording was running)."""
        ...


@runtime_checkable
class ReadyPose(Protocol):
    """A cell whose arm has a ready configuration that straight Cartesian programs start well
    from (far from the joint limits, the wrist free to turn either way)."""

    def go_ready(self) -> float:
        """Move the arm there through the arm port; returns the motion's duration [s]
        (0 when it is there already)."""
        ...


@runtime_checkable
class ReachChecker(Protocol):
    """A cell that knows its arm's kinematics well enough to say what it can reach."""

    def reachable(self, poses: ArrayLike) -> NDArray[np.bool_]:
        """Whether the arm can put its tool frame at each pose (K, 7) (world frame) from where
        its base is now; shape (K,)."""
        ...


@dataclass(frozen=True)
class HexapodRoutes:
    """A planned reconfiguration of every hexapod's top plate (thesis 3.23).

    Attributes
    ----------
    start, goal : str
        The workpiece whose layout the plates were at when planned ("" when they were between
        layouts) and the one they are planned for.
    plan : mapping
        Hexapod name -> ``(t, poses)``: times (K,) [s] and top-plate poses (K, 7) in the world
        frame, first pose the measured one (:data:`engine.programs.HexapodPlan`); a plate
        already at its goal pose has no entry (empty when every plate is there).
    routes : mapping of str to str
        Name of the route each hexapod of ``plan`` takes.
    margins : mapping of str to float
        Smallest limit margin [m or rad] along each hexapod's planned path.
    base_offset : float
        Largest distance [m] of the planning layout's hexapod bases from the installed ones.
    base_tolerance : float
        Largest ``base_offset`` [m] accepted as the installed layout.
    """

    start: str
    goal: str
    plan: Mapping[str, tuple[FloatArray, FloatArray]]
    routes: Mapping[str, str]
    margins: Mapping[str, float]
    base_offset: float
    base_tolerance: float


@runtime_checkable
class HexapodPlanner(Protocol):
    """A cell that knows its installed fixture layout and plans the hexapods' reconfiguration
    when it is needed: from the **measured** top plates via the neutral pose T0 to a
    workpiece's layout pose (3.23), verified densely against every leg limit. The stored
    artefact is the layout, never a path that must start where the plates happen to be."""

    def layout_poses(self) -> dict[str, dict[str, FloatArray]]:
        """Each workpiece's top-plate pose of each hexapod (7,), world frame:
        ``{workpiece: {hexapod: pose}}``."""
        ...

    def set_workpiece(self, name: str) -> None:
        """Record that the plates now hold ``name`` (raises BadInput for an unknown name)."""
        ...

    def plan_hexapods(self, goal: str, solution: Path | None = None) -> HexapodRoutes:
        """Routes from where the top plates are now to ``goal``'s layout poses in the installed
        layout, or in the layout solution file ``solution`` when its bases are the installed
        ones; raises BadInput when that is not so, when ``goal`` is unknown or no route is
        valid. A plate already at its goal pose is not in the plan."""
        ...

    def plan_document(self, start: str, goal: str) -> dict[str, Any]:
        """The layout module's plan ``start`` -> ``goal`` as plain JSON (``cell layout plan
        --json``, poses also in the world frame: ``poses_world``), even when refused; raises
        BadInput when the layout has no such workpiece."""
        ...

    def plan_plate(self, hexapod: str, goal: ArrayLike) -> HexapodRoutes:
        """The route of one top plate from where it is now to the world pose ``goal`` (7,): the
        straight route when it stays inside every limit (a taught program, thesis 3.2), else a
        via-T0 route (3.23); raises BadInput for an unknown hexapod or when no route is valid.
        A plate already at ``goal`` is not in the plan."""
        ...


@runtime_checkable
class FreeRunningClock(Protocol):
    """A clock that says whether its time passes by itself (a served cell in real-time mode):
    who shows such a cell must not advance its clock."""

    realtime: bool


# -- appended by the `stall` helper (issue 16 §1): a cell whose controller can stop answering --
@runtime_checkable
class LinkedCell(Protocol):
    """A cell reached over a link to the process that controls it (a cell server's client):
    the controller can stop answering, and the client can tell for how long without asking it
    (a run's heartbeat publishes it: ``cell runs ls`` says the cell server is stalled)."""

    def unanswered_for(self) -> float:
        """Seconds [wall] the oldest request now waiting has waited beyond the cell time it
        asked to sleep (0 when none waits); never sends anything."""
        ...


# -- appended by the `rate` helper (issue 15): per-run variation and the measuring station --
@dataclass(frozen=True)
class SeatReading:
    """What a measuring station reads of the part inserted last (thesis 4.1.3, Table 4.3).

    Attributes
    ----------
    height : float
        Height [m] of the part's top above the datum (world z).
    seated : bool
        The part went in without damage (the binary KPIs' OK).
    reason : str
        Why not, one line ("" when seated).
    """

    height: float
    seated: bool
    reason: str


@runtime_checkable
class Reseedable(Protocol):
    """A cell whose tolerances and noise are drawn per run from a seed (Run@Rate): the same
    seed and the same run give the same assembly, bit for bit."""

    def reseed(self, seed: int) -> None:
        """Draw this run's deviations from ``seed`` (the housing is placed anew); a seed
        that :func:`check_seed` refuses raises its BadInput and changes nothing."""
        ...


@runtime_checkable
class MeasuringStation(Protocol):
    """A cell that measures the assembly itself (a measuring station), not the robot's pose."""

    def measure_seated(self, feature: str, datum: ArrayLike | None) -> SeatReading:
        """Reading of part ``feature`` inserted (or screw fastened) last at the tool frame;
        heights above the taught reference pose ``datum`` (7,) of the nominal housing
        (None: from the seat)."""
        ...


# -- appended by the `contract` helper (issue 15 contract tests): the seeds ``reseed`` takes,
# -- checked once for every implementation (the simulated cell, the cell server and its client)
#: Largest seed of a run (``cell run --seed N``, :func:`engine.operations.runs.run_seeds`).
SEED_MAX = 2 ** 63 - 1


def check_seed(seed: object) -> int:
    """``seed`` as the ``int`` that :meth:`Reseedable.reseed` takes.

    Raises
    ------
    BadInput
        When it is not an integer in [0, :data:`SEED_MAX`] (a ``bool``, a float or a text is
        refused, not converted), in one line.
    """
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or \
            not 0 <= int(seed) <= SEED_MAX:
        raise BadInput(f"Expected a seed: an integer in [0, 2**63 - 1] (as `cell run NAME "
                       f"--seed N` takes), got {excerpt(seed)}")
    return int(seed)
