"""Independent check of a layout solution against its problem (``cell layout check``).

Everything is re-derived from the solution's bases p_b,i, workpiece poses p_w,j and cone angles
theta_ij with plain NumPy (3.9) and :mod:`sim.hexapod.kinematics`; the solver's own figures
(top plates, margins, objective) are only compared against. A problem with collision
constraints (3.22) is also verified with exact FCL distances
(:func:`sim.layout.collisions.verify_layout`): margin ``collision`` = clearance - Delta.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from skills.rotations import transform_from_pose

from .problem import LayoutProblem
from .solution import LayoutSolution
from .verify import criterion, layout_margins, max_violation, top_plates, violations


@dataclass
class CheckReport:
    """Outcome of :func:`check_solution`.

    Attributes
    ----------
    valid : bool
        Every margin >= -tol and the reported top plates agree with the re-derived ones.
    margins : dict of str to float
        Re-derived smallest slack per group (m or rad).
    max_violation : float
    objective : float
        Re-derived criterion (3.15), exact rotation log.
    top_plate_error : float
        Largest difference between reported and re-derived T_ij (position m or rotation rad).
    problems : list of str
        One line per reason the solution is not valid.
    violations : list of dict
        Named violated constraints (see :func:`sim.layout.verify.violations`).
    """

    valid: bool
    margins: dict[str, float]
    max_violation: float
    objective: float
    top_plate_error: float
    problems: list[str] = field(default_factory=list)
    violations: list[dict[str, Any]] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON types."""
        return {"valid": self.valid, "margins": self.margins,
                "max_violation": self.max_violation, "objective": self.objective,
                "top_plate_error": self.top_plate_error, "problems": self.problems,
                "violations": self.violations}


def check_solution(problem: LayoutProblem, solution: LayoutSolution, tol: float = 1e-7
                   ) -> CheckReport:
    """Re-derive every top plate and margin of ``solution`` and judge it.

    With ``problem.collisions`` set, the exact FCL clearance is checked too: margin
    ``collision`` (m, clearance minus the problem's Delta) and one line naming the closest
    colliding pair when there is a collision.

    Parameters
    ----------
    problem : LayoutProblem
    solution : LayoutSolution
    tol : float
        Accepted violation of any margin and mismatch of the reported top plates (m or rad).
    """
    problems: list[str] = []
    names_h = [h.name for h in problem.hexapods]
    names_w = [w.name for w in problem.workpieces]
    if solution.hexapod_names != names_h or solution.workpiece_names != names_w:
        problems.append(f"names differ: problem has hexapods {names_h} and workpieces "
                        f"{names_w}, solution {solution.hexapod_names} and "
                        f"{solution.workpiece_names}")
        return CheckReport(False, {}, float("inf"), float("nan"), float("inf"), problems)
    bases, pws, theta = solution.bases, solution.workpieces, solution.theta
    T = top_plates(problem, bases, pws, theta)
    reported = transform_from_pose(solution.top_plates)
    pos_err = float(np.max(np.abs(T[..., :3, 3] - reported[..., :3, 3])))
    rot_err = float(np.max(np.abs(T[..., :3, :3] - reported[..., :3, :3])))
    top_err = max(pos_err, rot_err)
    if top_err > tol:
        problems.append(f"reported top plates differ from (3.9) by {top_err:.3g} (> {tol:g})")
    margins = layout_margins(problem, bases, pws, theta)
    viol = max_violation(margins)
    found = violations(problem, bases, pws, theta, tol=tol)
    if viol > tol:
        worst = min(margins, key=lambda k: margins[k])
        problems.append(f"margin {worst} = {margins[worst]:.3g} < -{tol:g}; "
                        f"{len(found)} violated constraint(s)")
    if problem.collisions is not None:
        from .collisions import verify_layout

        coll = verify_layout(problem, solution)
        margins["collision"] = float(coll.min_clearance - coll.min_distance)
        if not coll.ok:
            problems.append(f"{len(coll.violations)} collision(s); closest: "
                            f"{coll.violations[0].describe()}")
        viol = max(viol, -margins["collision"], 0.0)
    if solution.status != "optimal":
        problems.append(f"solution status is {solution.status!r}, not 'optimal'")
    return CheckReport(not problems, margins, viol, criterion(problem, bases, pws, theta),
                       top_err, problems, found)
