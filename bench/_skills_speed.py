"""Benchmarks 3 and 4: speed next to ``movement_primitives`` and reproduction accuracy.

Workloads follow the research notes (motion-primitives.md, section 6): minimum-jerk
demonstrations at 1 kHz; the peer is configured with the same gains (``alpha_y = 48``,
``beta_y = 12``), ``dt = int_dt = 1 ms`` and the same number of weights per dimension. Its phase
decay and basis are its own (fixed by the library); that does not change the amount of work.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial
from typing import Any

import numpy as np
import skills_data as sd
from _skills_common import Goal, Section, interleaved_medians, missing_piece
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
DT = 0.001
ALPHA_Z, BETA_Z = 48.0, 12.0
PEER_STEPS = ("rk4-cython", "euler-cython")


def _peer() -> Any | None:
    try:
        import movement_primitives.dmp as mp_dmp
    except ImportError:
        return None
    return mp_dmp


def joint_demo(n_dims: int, n_samples: int) -> tuple[FloatArray, FloatArray]:
    """Minimum-jerk demonstration from 0 to ``linspace(1, 2, n_dims)`` [rad], 1 kHz samples."""
    t = np.asarray(np.arange(n_samples) * DT, dtype=np.float64)
    return t, sd.minimum_jerk(t, np.zeros(n_dims), np.linspace(1.0, 2.0, n_dims), float(t[-1]))


def pose_demo(n_samples: int) -> tuple[FloatArray, FloatArray]:
    """Pose demonstration (K, 7): minimum-jerk position and a 2.5 rad rotation about a fixed
    axis with the same minimum-jerk progress (SLERP), quaternions [w, x, y, z]."""
    t = np.asarray(np.arange(n_samples) * DT, dtype=np.float64)
    u = sd.minimum_jerk_progress(t / t[-1])
    pos = np.array([0.4, -0.1, 0.3]) + u[:, None] * np.array([0.3, 0.5, -0.2])
    axis = np.array([0.3, -0.2, 0.9])
    axis /= np.linalg.norm(axis)
    half = 0.5 * (0.3 + 2.5 * u)
    quat = np.column_stack([np.cos(half), np.sin(half)[:, None] * axis])
    return t, np.asarray(np.column_stack([pos, quat]), dtype=np.float64)


def _relative_rmse(y: FloatArray, ref: FloatArray) -> float:
    """Largest per-dimension RMSE divided by that dimension's range of motion."""
    rmse = np.sqrt(np.mean((y - ref) ** 2, axis=0))
    return float(np.max(rmse / np.ptp(ref, axis=0)))


def _angle_error(q: FloatArray, ref: FloatArray) -> float:
    """Mean rotation angle [rad] between quaternion rows (sign-invariant)."""
    dots = np.clip(np.abs(np.sum(q * ref, axis=1)), 0.0, 1.0)
    return float(np.mean(2.0 * np.arccos(dots)))


def _peer_dmp(mp_dmp: Any, t: FloatArray, y: FloatArray, n_weights: int) -> Any:
    dmp = mp_dmp.DMP(y.shape[1], execution_time=float(t[-1]), dt=DT,
                     n_weights_per_dim=n_weights, int_dt=DT, alpha_y=ALPHA_Z, beta_y=BETA_Z)
    dmp.imitate(t, y)
    return dmp


def _peer_cartesian(mp_dmp: Any, t: FloatArray, poses: FloatArray, n_weights: int) -> Any:
    dmp = mp_dmp.CartesianDMP(execution_time=float(t[-1]), dt=DT, n_weights_per_dim=n_weights,
                              int_dt=DT, alpha_y=ALPHA_Z, beta_y=BETA_Z)
    dmp.imitate(t, poses)
    return dmp


def _peer_steps(dmp: Any, start: FloatArray, n: int) -> Callable[[], None]:
    def run() -> None:
        dmp.reset()
        y, yd = start.copy(), np.zeros_like(start)
        for _ in range(n):
            y, yd = dmp.step(y, yd)
    return run


def bench_speed(rng: np.random.Generator, quick: bool) -> Section:
    """Median wall times, ours next to the peer's, with ratios ours/peer."""
    del rng  # deterministic workloads
    reps = 3 if quick else 20
    sec = Section("speed",
                  "3. Speed, side by side with movement_primitives (median of "
                  f"{reps} repeats taken in turns with the peer, warm-up excluded)",
                  ["workload", "unit", "ours", "peer rk4-cython", "peer euler-cython",
                   "ours/peer"])
    try:
        from skills.cartesian_dmp import CartesianDMP
        from skills.dmp import DMP
    except ImportError as exc:
        sec.notes.append(f"skipped: skills piece missing ({missing_piece(exc)})")
        for name, thr, op in (("fit, 7 DoF x 1000 samples [ms]", 2.0, "<="),
                              ("one control step, 7 DoF [us]", 20.0, "<=")):
            sec.goals.append(Goal(name, None, thr, op))
        return sec
    mp_dmp = _peer()
    if mp_dmp is None:
        sec.notes.append("movement_primitives is not installed: peer columns and ratio goals "
                         "skipped (pip install cython wheel setuptools pytransform3d && pip "
                         "install --no-build-isolation movement-primitives==0.9.1)")
    n_steps = 1000
    t_fit, y_fit = joint_demo(7, 1000)
    t_cfit, p_cfit = pose_demo(1000)

    def measure(name: str, unit: str, fns: dict[str, Callable[[], Any]], scale: float
                ) -> dict[str, Any]:
        """Time ours and the peer's callables in turns; ``scale`` converts seconds to the unit
        (steps/s rows pass a negative number of steps: value = steps / time)."""
        med = interleaved_medians(fns, reps)
        val = {k: (-scale / v if scale < 0 else v * scale) for k, v in med.items()}
        peer = {k: v for k, v in val.items() if k != "ours"}
        best = (max(peer.values()) if unit == "steps/s" else min(peer.values())) if peer \
            else None
        out = {"workload": name, "unit": unit, "ours": val["ours"],
               "peer rk4-cython": peer.get("rk4-cython"),
               "peer euler-cython": peer.get("euler-cython"),
               "ours/peer": None if best is None else val["ours"] / best}
        sec.rows.append(out)
        return out

    # Fit.
    fns: dict[str, Callable[[], Any]] = {
        "ours": partial(DMP.fit, t_fit, y_fit, n_weights=20)}
    if mp_dmp is not None:
        fns["rk4-cython"] = partial(_peer_dmp, mp_dmp, t_fit, y_fit, 20)
    ours_fit = measure("fit 7 DoF, 1000 samples, 20 weights", "ms", fns, 1e3)["ours"]

    # Roll-outs.
    ratios: dict[str, float | None] = {}
    for n_dims, n_w in ((7, 20), (50, 60)):
        t, y = joint_demo(n_dims, n_steps + 1)
        fns = {"ours": partial(DMP.fit(t, y, n_weights=n_w).rollout, dt=DT)}
        if mp_dmp is not None:
            p = _peer_dmp(mp_dmp, t, y, n_w)
            for fn in PEER_STEPS:
                fns[fn] = partial(p.open_loop, step_function=fn)
        r = measure(f"roll-out {n_dims} DoF, {n_w} weights, 1 s at 1 kHz", "steps/s", fns,
                    -n_steps)
        ratios[f"{n_dims}/{n_w}"] = r["ours/peer"]
        if n_dims == 50:
            sec.rows.append({"workload": "  same, time per 1 s roll-out", "unit": "ms",
                             **{k: (None if r[k] is None else n_steps / r[k] * 1e3)
                                for k in ("ours", "peer rk4-cython", "peer euler-cython")},
                             "ours/peer": None if r["ours/peer"] is None
                             else 1.0 / r["ours/peer"]})

    # Control step.
    t, y = joint_demo(7, n_steps + 1)
    stepper = DMP.fit(t, y, n_weights=20).stepper(DT)

    def ours_steps() -> None:
        stepper.reset()
        for _ in range(n_steps):
            stepper.step()
    fns = {"ours": ours_steps}
    if mp_dmp is not None:
        fns["rk4-cython"] = _peer_steps(_peer_dmp(mp_dmp, t, y, 20), y[0], n_steps)
    step_us = measure("one control step, 7 DoF, 20 weights", "us", fns,
                      1e6 / n_steps)["ours"]

    # AL-DMP (no counterpart in the peer).
    try:
        from skills.aldmp import ALDMP
    except ImportError as exc:
        sec.notes.append(f"AL-DMP rows skipped ({missing_piece(exc)})")
    else:
        measure("AL-DMP fit 7 DoF, 1000 samples, 20 + 20 weights", "ms",
                {"ours": partial(ALDMP.fit, t_fit, y_fit, n_weights=20, n_speed_weights=20)},
                1e3)
        al = ALDMP.fit(t, y, n_weights=20, n_speed_weights=20)
        n_al = len(al.rollout(dt=DT)[0]) - 1
        measure(f"AL-DMP roll-out 7 DoF (Algorithm 1), {n_al} steps at 1 kHz", "steps/s",
                {"ours": partial(al.rollout, dt=DT)}, -n_al)

    # Cartesian.
    fns = {"ours": partial(CartesianDMP.fit, t_cfit, p_cfit, n_weights=20)}
    if mp_dmp is not None:
        fns["rk4-cython"] = partial(_peer_cartesian, mp_dmp, t_cfit, p_cfit, 20)
    ours_cfit = measure("Cartesian fit, 1000 samples, 20 weights", "ms", fns, 1e3)["ours"]
    t, poses = pose_demo(n_steps + 1)
    fns = {"ours": partial(CartesianDMP.fit(t, poses, n_weights=20).rollout, dt=DT)}
    if mp_dmp is not None:
        pc = _peer_cartesian(mp_dmp, t, poses, 20)
        for fn in PEER_STEPS:
            fns[fn] = partial(pc.open_loop, step_function=fn)
    measure("Cartesian roll-out, 1 s at 1 kHz", "steps/s", fns, -n_steps)

    sec.goals += [
        Goal("fit, 7 DoF x 1000 samples", ours_fit, 2.0, "<=", "ms"),
        Goal("Cartesian fit, 1000 samples", ours_cfit, 10.0, "<=", "ms"),
        Goal("one control step, 7 DoF", step_us, 20.0, "<=", "us"),
    ]
    for key, ratio in ratios.items():
        sec.goals.append(Goal(f"roll-out steps/s vs peer's fastest ({key.replace('/', ' DoF, ')}"
                              " weights)", ratio, 2.0, ">=", "x", skipped=mp_dmp is None))
    sec.notes.append("ours/peer: ratio of the row's quantity against the peer's better step "
                     "function (times: < 1 is faster; steps/s: > 1 is faster). Peer Cartesian "
                     "roll-outs use its Cython quaternion step for orientation.")
    return sec


def bench_accuracy(rng: np.random.Generator, quick: bool) -> Section:
    """Reproduction of a minimum-jerk demonstration at its own 1 ms step."""
    del rng, quick
    sec = Section("accuracy",
                  "4. Reproduction accuracy: minimum-jerk demonstration (1 s, 1001 samples) "
                  "rolled out at its own 1 ms step, compared sample for sample",
                  ["model", "weights", "relative RMSE", "relative RMSE vs demo shifted +1",
                   "mean angle [rad]"])
    try:
        from skills.aldmp import ALDMP
        from skills.cartesian_dmp import CartesianDMP
        from skills.dmp import DMP
    except ImportError as exc:
        sec.notes.append(f"skipped: skills piece missing ({missing_piece(exc)})")
        sec.goals.append(Goal("DMP reproduction, relative RMSE (50 weights)", None, 1e-5, "<="))
        return sec
    mp_dmp = _peer()
    t, y = joint_demo(7, 1001)
    rel: dict[int, float] = {}
    for n_w in (20, 50):
        ty, yy = DMP.fit(t, y, n_weights=n_w).rollout(dt=DT)
        rel[n_w] = _relative_rmse(yy, y) if yy.shape == y.shape else float("nan")
        sec.rows.append({"model": "ours DMP (7 DoF)", "weights": n_w, "relative RMSE": rel[n_w],
                         "relative RMSE vs demo shifted +1": _relative_rmse(yy[:-1], y[1:])})
        if mp_dmp is not None:
            _, yp = _peer_dmp(mp_dmp, t, y, n_w).open_loop()
            sec.rows.append({"model": "peer DMP rk4-cython", "weights": n_w,
                             "relative RMSE": _relative_rmse(yp, y),
                             "relative RMSE vs demo shifted +1": _relative_rmse(yp[:-1], y[1:])})
    ds = ALDMP.fit(t, y, n_weights=50, n_speed_weights=50)
    ta, ya = ds.rollout(dt=DT)
    k = min(len(ya), len(y))
    sec.rows.append({"model": "ours AL-DMP, Algorithm 1 (7 DoF)", "weights": 50,
                     "relative RMSE": _relative_rmse(ya[:k], y[:k])})
    _, yc = ds.to_dmp(dt=DT).rollout(dt=DT)
    k = min(len(yc), len(y))
    sec.rows.append({"model": "ours AL-DMP -> DMP (3.3.4)", "weights": 50,
                     "relative RMSE": _relative_rmse(yc[:k], y[:k])})
    k = min(len(yc), len(ya))
    conversion = _relative_rmse(yc[:k], ya[:k])
    sec.rows.append({"model": "ours AL-DMP -> DMP against its AL-DMP", "weights": 50,
                     "relative RMSE": conversion})
    t, poses = pose_demo(1001)
    _, pc = CartesianDMP.fit(t, poses, n_weights=50).rollout(dt=DT)
    sec.rows.append({"model": "ours Cartesian DMP", "weights": 50,
                     "relative RMSE": _relative_rmse(pc[:, :3], poses[:, :3]),
                     "mean angle [rad]": _angle_error(pc[:, 3:], poses[:, 3:])})
    if mp_dmp is not None:
        _, pp = _peer_cartesian(mp_dmp, t, poses, 50).open_loop()
        sec.rows.append({"model": "peer Cartesian DMP", "weights": 50,
                         "relative RMSE": _relative_rmse(pp[:, :3], poses[:, :3]),
                         "relative RMSE vs demo shifted +1":
                             _relative_rmse(pp[:-1, :3], poses[1:, :3]),
                         "mean angle [rad]": _angle_error(pp[:, 3:], poses[:, 3:])})
    sec.notes.append("relative RMSE: largest per-DoF RMSE divided by that DoF's range of motion "
                     "(position part for Cartesian). 'shifted +1' compares roll-out sample k with "
                     "demonstration sample k+1 and exposes a one-step phase lead.")
    sec.goals.append(Goal("DMP reproduction, relative RMSE (50 weights)", rel[50], 1e-5, "<="))
    sec.goals.append(Goal("AL-DMP -> DMP conversion against the AL-DMP (3.3.4)", conversion,
                          1e-4, "<="))
    return sec
