"""Assembly of the layout programme (3.17) with (3.18)-(3.21) as one CasADi/IPOPT solver.

Variables x = [p_b,1 .. p_b,N, p_w,1 .. p_w,M, theta_11 .. theta_MN] (6N + 6M + MN, theta in
workpiece-major order ``theta[j, i]``). The pair function of :mod:`sim.layout.symbolic` is built
once per distinct geometry and called for every hexapod-workpiece pair of an MX graph.

Extra constraints (collisions, 3.22) plug in through :class:`ConstraintBuilder`.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from .problem import AXES, LayoutProblem
from .symbolic import PAIR_ROWS, PairFunction, build_pair_function, build_workpiece_function

FloatArray = NDArray[np.float64]
#: casadi.nlpsol, untyped (its stubs reject MX problem dicts).
_nlpsol: Any = ca.nlpsol

_PAIR_LIMITS = [("leg_length", k) for k in range(6)] + [("base_angle", k) for k in range(6)] \
    + [("top_angle", k) for k in range(6)] + [("top_rotation", None)]


@dataclass
class LayoutVariables:
    """Symbolic views of the decision vector, for constraint builders.

    Attributes
    ----------
    x : casadi.MX, shape (n_x, 1)
    bases : list of casadi.MX (6, 1)
        p_b,i.
    workpieces : list of casadi.MX (6, 1)
        p_w,j.
    theta : list of list of casadi.MX (1, 1)
        ``theta[j][i]``.
    top2base : list of list of casadi.MX (4, 4)
        ``top2base[j][i]`` = T_ij of (3.9).
    """

    x: ca.MX
    bases: list[ca.MX]
    workpieces: list[ca.MX]
    theta: list[list[ca.MX]]
    top2base: list[list[ca.MX]] = field(default_factory=list)


@dataclass
class ConstraintBlock:
    """Rows lower <= rows <= upper added to the programme, with one label per row.

    ``labels[k]`` is a mapping such as ``{"hexapod": "H1", "workpiece": "X07",
    "limit": "collision"}``; ``scale[k]`` converts a residual of row k to m or rad.
    """

    rows: ca.MX
    lower: FloatArray
    upper: FloatArray
    labels: list[dict[str, Any]]
    scale: FloatArray


class ConstraintBuilder(Protocol):
    """A family of extra constraints, e.g. the collision proxy of 3.22.

    ``name`` is its margin group; ``build`` returns its rows over the layout variables;
    ``verify`` re-checks a finished layout exactly (e.g. with FCL) and returns margin groups
    (m or rad, >= 0 satisfied) that are merged into the solution's ``margins``.
    """

    name: str

    def build(self, problem: LayoutProblem, variables: LayoutVariables) -> ConstraintBlock:
        """Rows of this constraint family."""
        ...

    def verify(self, problem: LayoutProblem, bases: FloatArray, workpieces: FloatArray,
               theta: FloatArray) -> dict[str, float]:
        """Exact margins of a finished layout."""
        ...


def variable_bounds(problem: LayoutProblem) -> tuple[FloatArray, FloatArray]:
    """Bounds (3.19)-(3.21) of x; equal bounds lock a DoF (non-conical anchors lock theta=0)."""
    lo = [h.base_bounds[0] for h in problem.hexapods] + \
        [w.pose_bounds[0] for w in problem.workpieces]
    hi = [h.base_bounds[1] for h in problem.hexapods] + \
        [w.pose_bounds[1] for w in problem.workpieces]
    tlo, thi = [], []
    for w in problem.workpieces:
        for a in w.anchors:
            tlo.append(w.theta_bounds[0] if a.conical else 0.0)
            thi.append(w.theta_bounds[1] if a.conical else 0.0)
    return (np.concatenate(lo + [np.array(tlo)]), np.concatenate(hi + [np.array(thi)]))


def pack(bases: FloatArray, workpieces: FloatArray, theta: FloatArray) -> FloatArray:
    """x from (N, 6), (M, 6), (M, N)."""
    return np.concatenate([bases.ravel(), workpieces.ravel(), theta.ravel()])


def unpack(problem: LayoutProblem, x: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(bases (N, 6), workpieces (M, 6), theta (M, N)) from x."""
    N, M = problem.n_hexapods, problem.n_workpieces
    x = np.asarray(x, dtype=np.float64).ravel()
    return (x[:6 * N].reshape(N, 6), x[6 * N:6 * (N + M)].reshape(M, 6),
            x[6 * (N + M):].reshape(M, N))


#: Per-iteration hook: (iteration, objective, max scaled violation in m or rad) -> stop?
IterationHook = Callable[[int, float, float], bool]


#: IPOPT return statuses of a solve stopped by its wall-clock limit.
TIMED_OUT = frozenset({"Maximum_WallTime_Exceeded", "Maximum_CpuTime_Exceeded"})


class _IterationCallback(ca.Callback):
    """CasADi ``iteration_callback`` after every IPOPT iteration (iteration 0 is the start
    point): stops IPOPT (User_Requested_Stop) once ``time.monotonic()`` passes ``deadline``
    (setting ``timed_out``), else calls the :data:`IterationHook` (if any), whose true return
    value stops IPOPT too."""

    def __init__(self, hook: IterationHook | None, n_x: int, lbg: FloatArray, ubg: FloatArray,
                 scale: FloatArray) -> None:
        ca.Callback.__init__(self)
        self._hook, self._n_x, self._lbg, self._ubg, self._scale = hook, n_x, lbg, ubg, scale
        self.count = 0
        self.deadline: float | None = None
        self.timed_out = False
        self.construct("layout_iteration", {})

    def get_n_in(self) -> int:
        return int(ca.nlpsol_n_out())

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return str(ca.nlpsol_out(i))

    def get_name_out(self, i: int) -> str:
        return "stop"

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        size = {"f": 1, "x": self._n_x, "lam_x": self._n_x, "g": self._lbg.size,
                "lam_g": self._lbg.size}.get(str(ca.nlpsol_out(i)), 0)
        return ca.Sparsity.dense(size) if size else ca.Sparsity(0, 0)

    def eval(self, arg: Sequence[ca.DM]) -> list[int]:
        if self.deadline is not None and time.monotonic() > self.deadline:
            self.timed_out = True
            return [1]
        if self._hook is None:
            return [0]
        g = np.array(arg[2]).ravel()
        viol = np.maximum(np.nan_to_num(self._lbg - g, neginf=0.0),
                          np.nan_to_num(g - self._ubg, neginf=0.0)) * self._scale
        it, self.count = self.count, self.count + 1
        stop = self._hook(it, float(arg[1]), float(max(float(np.max(viol, initial=0.0)), 0.0)))
        return [1 if stop else 0]


class LayoutNLP:
    """The layout programme, built once and solved from any number of starts.

    Parameters
    ----------
    problem : LayoutProblem
    extra_constraints : sequence of ConstraintBuilder
        Added rows (e.g. collisions).
    expand : bool or None
        Expand the MX graph to SX before solving: about 1.6x faster IPOPT iterations but a 4-5x
        slower build (0.2 s instead of 0.04 s at 6 x 6), and prohibitive with hundreds of
        collision rows (11 s instead of 0.4 s for the headlights). ``None`` (default): expand
        exactly when there are no extra constraints.
    ipopt_options : dict, optional
        Overrides of the IPOPT options (``"tol"``, ``"mu_strategy"``, ...).
    on_iteration : IterationHook, optional
        Called after every IPOPT iteration of :meth:`solve` (progress of background jobs);
        returning True stops the solve.
    """

    def __init__(self, problem: LayoutProblem, extra_constraints: Sequence[ConstraintBuilder] = (),
                 *, expand: bool | None = None, ipopt_options: dict[str, Any] | None = None,
                 on_iteration: IterationHook | None = None) -> None:
        t_start = time.perf_counter()
        self.problem = problem
        N, M = problem.n_hexapods, problem.n_workpieces
        self.n_x = 6 * (N + M) + M * N
        x = ca.MX.sym("x", self.n_x)
        bases = [x[6 * i:6 * i + 6] for i in range(N)]
        pws = [x[6 * (N + j):6 * (N + j) + 6] for j in range(M)]
        off = 6 * (N + M)
        theta = [[x[off + j * N + i] for i in range(N)] for j in range(M)]
        variables = LayoutVariables(x, bases, pws, theta, [[] for _ in range(M)])
        lam_r = problem.orientation_weight
        cache: dict[str, PairFunction] = {}
        pair_fns = []
        for h in problem.hexapods:
            key = repr(h.geometry.to_dict())
            if key not in cache:
                cache[key] = build_pair_function(h.geometry, lam_r)
            pair_fns.append(cache[key])
        wfn = build_workpiece_function(lam_r)
        cost: Any = 0
        rows, lower, upper, scale = [], [], [], []
        labels: list[dict[str, Any]] = []
        for j, w in enumerate(problem.workpieces):
            cost += problem.workpiece_weight * wfn(pws[j], ca.DM(w.desired_pose))
            for i, h in enumerate(problem.hexapods):
                pf = pair_fns[i]
                c, g, T = pf.function(bases[i], pws[j], theta[j][i], ca.DM(w.anchors[i].pose))
                variables.top2base[j].append(T)
                cost += c
                rows.append(g)
                lower.append(pf.lower)
                upper.append(pf.upper)
                scale.append(pf.scale)
                labels += [{"hexapod": h.name, "workpiece": w.name,
                            "leg": None if k is None else k + 1, "limit": lim}
                           for lim, k in _PAIR_LIMITS]
        a_h = problem.min_base_distance
        if a_h is not None and N > 1:
            for i in range(N):
                for m in range(i + 1, N):
                    rows.append(ca.sumsqr(bases[i][:2] - bases[m][:2]))
                    lower.append(np.array([a_h**2]))
                    upper.append(np.array([np.inf]))
                    scale.append(np.array([1.0 / max(2.0 * a_h, 1e-3)]))
                    labels.append({"hexapod": f"{problem.hexapods[i].name}-"
                                   f"{problem.hexapods[m].name}", "workpiece": None,
                                   "leg": None, "limit": "base_distance"})
        self.extra_constraints = list(extra_constraints)
        for builder in self.extra_constraints:
            block = builder.build(problem, variables)
            rows.append(block.rows)
            lower.append(np.asarray(block.lower, dtype=np.float64).ravel())
            upper.append(np.asarray(block.upper, dtype=np.float64).ravel())
            scale.append(np.asarray(block.scale, dtype=np.float64).ravel())
            labels += block.labels
        self.variables = variables
        self.cost = cost
        self.g = ca.vertcat(*rows)
        self.lbg, self.ubg = np.concatenate(lower), np.concatenate(upper)
        self.scale = np.concatenate(scale)
        self.labels = labels
        self.lbx, self.ubx = variable_bounds(problem)
        self.expand = not self.extra_constraints if expand is None else bool(expand)
        options = {"tol": 1e-10, "constr_viol_tol": 1e-10, "acceptable_tol": 1e-8,
                   "acceptable_constr_viol_tol": 1e-10, "bound_relax_factor": 1e-10,
                   "max_iter": problem.max_iterations, "print_level": 0, "sb": "yes",
                   "mu_strategy": "adaptive", "max_wall_time": float(problem.time_limit)}
        options.update(ipopt_options or {})
        self.ipopt_options = options
        self._hook = _IterationCallback(on_iteration, self.n_x, self.lbg, self.ubg, self.scale)
        hook_opts = {"iteration_callback": self._hook}
        self.solver = _nlpsol("layout", "ipopt", {"x": x, "f": cost, "g": self.g},
                                {"ipopt": options, "print_time": False,
                                 "expand": self.expand, "error_on_fail": False, **hook_opts})
        self._elastic: ca.Function | None = None
        self.build_seconds = time.perf_counter() - t_start
        self.n_rows = int(self.g.shape[0])
        if not len(labels) == self.n_rows == len(self.lbg):
            raise RuntimeError(f"constraint bookkeeping broken: {len(labels)} labels, "
                               f"{self.n_rows} rows, {len(self.lbg)} bounds")
        self.n_pair_rows = PAIR_ROWS
        self._g_fn = ca.Function("g", [x], [self.g])

    def rows_at(self, x: FloatArray) -> FloatArray:
        """Constraint rows g(x), shape (n_rows,)."""
        return np.array(self._g_fn(x)).ravel()

    def solve(self, x0: FloatArray, deadline: float | None = None) -> dict[str, Any]:
        """Run IPOPT from x0.

        Parameters
        ----------
        x0 : ndarray, shape (n_x,)
            Start point.
        deadline : float, optional
            ``time.monotonic()`` at which IPOPT is stopped (besides its own ``max_wall_time``
            of ``problem.time_limit`` per solve).

        Returns
        -------
        dict
            ``x`` (n_x,), ``return_status`` (IPOPT's string), ``iterations``, ``seconds``,
            ``lam_x`` (n_x,) bound multipliers, ``timed_out`` (stopped by the deadline or by
            IPOPT's wall-time limit).
        """
        t = time.perf_counter()
        self._hook.count = 0
        self._hook.deadline = deadline
        self._hook.timed_out = False
        out = self.solver(x0=x0, lbx=self.lbx, ubx=self.ubx, lbg=self.lbg, ubg=self.ubg)
        stats = self.solver.stats()
        status = str(stats["return_status"])
        return {"x": np.array(out["x"]).ravel(), "return_status": status,
                "iterations": int(stats.get("iter_count", 0)),
                "seconds": time.perf_counter() - t, "lam_x": np.array(out["lam_x"]).ravel(),
                "timed_out": self._hook.timed_out or status in TIMED_OUT}

    def elastic_solve(self, x0: FloatArray, criterion_weight: float = 1e-6) -> dict[str, Any]:
        """Elastic (L1 slack-penalised) re-solve: min sum(s) + w c(x) s.t. relaxed rows.

        Every row gets one slack s_k >= 0 in m or rad (residual times ``scale``):
        scale_k (g_k - lb_k) + s_k >= 0 and scale_k (ub_k - g_k) + s_k >= 0; the variable bounds
        (3.19)-(3.21) stay hard. The slacks name the constraints that cannot be met together.

        Returns
        -------
        dict
            ``x`` (n_x,), ``slack`` (n_rows,), ``return_status``, ``iterations``, ``seconds``,
            ``lam_x`` (n_x,).
        """
        t = time.perf_counter()
        if self._elastic is None:
            s = ca.MX.sym("s", self.n_rows)
            sc = ca.DM(self.scale)
            lo_rows = np.flatnonzero(np.isfinite(self.lbg))
            hi_rows = np.flatnonzero(np.isfinite(self.ubg))
            parts = []
            if lo_rows.size:
                parts.append(sc[lo_rows] * (self.g[lo_rows] - ca.DM(self.lbg[lo_rows]))
                             + s[lo_rows])
            if hi_rows.size:
                parts.append(sc[hi_rows] * (ca.DM(self.ubg[hi_rows]) - self.g[hi_rows])
                             + s[hi_rows])
            z = ca.vertcat(self.variables.x, s)
            opts = dict(self.ipopt_options)
            opts.update({"max_iter": max(3000, self.problem.max_iterations), "tol": 1e-10,
                         "mu_strategy": "monotone"})
            self._elastic = _nlpsol(
                "layout_elastic", "ipopt",
                {"x": z, "f": ca.sum1(s) + criterion_weight * self.cost,
                 "g": ca.vertcat(*parts)},
                {"ipopt": opts, "print_time": False, "expand": self.expand,
                 "error_on_fail": False})
            self._elastic_ng = int(sum(p.shape[0] for p in parts))
        gval = self.rows_at(x0)
        viol = np.maximum(np.nan_to_num(self.lbg - gval, neginf=0.0),
                          np.nan_to_num(gval - self.ubg, neginf=0.0)) * self.scale
        s0 = np.maximum(viol, 0.0) + 1e-3
        lbz = np.concatenate([self.lbx, np.zeros(self.n_rows)])
        ubz = np.concatenate([self.ubx, np.full(self.n_rows, np.inf)])
        out = self._elastic(x0=np.concatenate([x0, s0]), lbx=lbz, ubx=ubz,
                            lbg=np.zeros(self._elastic_ng), ubg=np.full(self._elastic_ng, np.inf))
        stats = self._elastic.stats()
        zval = np.array(out["x"]).ravel()
        return {"x": zval[:self.n_x], "slack": zval[self.n_x:],
                "return_status": stats["return_status"],
                "iterations": int(stats.get("iter_count", 0)),
                "seconds": time.perf_counter() - t,
                "lam_x": np.array(out["lam_x"]).ravel()[:self.n_x]}


def bound_labels(problem: LayoutProblem) -> list[dict[str, Any]]:
    """One label per entry of x (for naming active bounds)."""
    out: list[dict[str, Any]] = []
    for h in problem.hexapods:
        out += [{"hexapod": h.name, "workpiece": None, "leg": None,
                 "limit": f"base_bounds.{a}"} for a in AXES]
    for w in problem.workpieces:
        out += [{"hexapod": None, "workpiece": w.name, "leg": None,
                 "limit": f"workpiece_bounds.{a}"} for a in AXES]
    for w in problem.workpieces:
        out += [{"hexapod": h.name, "workpiece": w.name, "leg": None, "limit": "theta_bounds"}
                for h in problem.hexapods]
    return out
