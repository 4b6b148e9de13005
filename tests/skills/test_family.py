"""SkillFamily: generalisation of DMP and AL-DMP over query points (3.63)-(3.69)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from skills.aldmp import ALDMP
from skills.dmp import DMP
from skills.errors import (
    NonFiniteError,
    OutOfRegionError,
    ShapeError,
    SkillsError,
    TooFewSamplesError,
    UnknownOptionError,
)
from skills.family import Primitive, SkillFamily
from skills.lwr import Method
from skills.ptp import minimum_jerk

# ---- a smooth synthetic family: planar reaches through a via point at s = L/2 ------------
# Path P(p) = p g + 4 p (1 - p) h(g) n(g), n the unit normal of g, h = 0.1 + 0.3 g_y: a
# symmetric parabola, so the via point (p = 1/2) lies at half the arc length. Timing
# p = mj(t / T)^a with a random exponent a in [0.7, 1.4] and duration T in [1, 2] s.


def _path(g: np.ndarray, p: np.ndarray) -> np.ndarray:
    n = np.array([-g[1], g[0]]) / np.linalg.norm(g)
    return p[:, None] * g + (4 * p * (1 - p) * (0.1 + 0.3 * g[1]))[:, None] * n


def _reference(g: np.ndarray, n: int = 201) -> np.ndarray:
    """True path at n points uniform in arc length."""
    P = _path(g, np.linspace(0.0, 1.0, 4001))
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(P, axis=0), axis=1))]
    u = np.linspace(0.0, s[-1], n)
    return np.c_[np.interp(u, s, P[:, 0]), np.interp(u, s, P[:, 1])]


def _by_arc(y: np.ndarray, n: int = 201) -> np.ndarray:
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(y, axis=0), axis=1))]
    u = np.linspace(0.0, s[-1], n)
    return np.column_stack([np.interp(u, s, c) for c in y.T])


def _demo(g: np.ndarray, a: float, T: float, dt: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
    t = np.linspace(0.0, T, int(round(T / dt)) + 1)
    return t, _path(g, minimum_jerk([0.0], [1.0], T, t).y[:, 0] ** a)


Demos = list[tuple[np.ndarray, np.ndarray]]
Data = tuple[np.ndarray, Demos]


def _family_data(rng: np.random.Generator, n_side: int = 6) -> Data:
    G = np.stack(np.meshgrid(np.linspace(0.4, 0.6, n_side), np.linspace(-0.2, 0.2, n_side)),
                 axis=-1).reshape(-1, 2)
    G = G + rng.uniform(-0.005, 0.005, size=G.shape)
    demos = [_demo(g, rng.uniform(0.7, 1.4), rng.uniform(1.0, 2.0)) for g in G]
    return G, demos


def _spatial(prim: Primitive) -> np.ndarray:
    if isinstance(prim, ALDMP):
        return prim.path(201)[1]
    return _by_arc(prim.rollout(0.001)[1])


def _path_error(prim: Primitive, g: np.ndarray) -> np.ndarray:
    return np.linalg.norm(_spatial(prim) - _reference(g), axis=1)


@pytest.fixture(scope="module")
def data() -> Data:
    return _family_data(np.random.default_rng(0))


@pytest.fixture(scope="module", params=["aldmp", "dmp"])
def family(request: pytest.FixtureRequest, data: Data) -> SkillFamily:
    G, demos = data
    return SkillFamily.fit(demos, G, kind=request.param)


# ---- generalisation -------------------------------------------------------------------------

def test_fit_keeps_one_primitive_per_demonstration(family: SkillFamily) -> None:
    cls = ALDMP if family.kind == "aldmp" else DMP
    assert family.n_demos == 36 and len(family.primitives_) == 36
    assert all(isinstance(p, cls) for p in family.primitives_)
    assert family.queries_.shape == (36, 2)
    assert family.method == "linear"


def test_generalized_primitive_matches_a_held_out_demonstration(family: SkillFamily) -> None:
    rng = np.random.default_rng(1)
    # Measured on this family (max over 10 interior queries): AL-DMP 1.0 mm, DMP 6.3 mm (the
    # DMP weights also encode the random timing laws, which LWR cannot predict from the goal).
    bound = 2e-3 if family.kind == "aldmp" else 1e-2
    for q in rng.uniform([0.42, -0.18], [0.58, 0.18], size=(5, 2)):
        prim = family.generalize(q)
        assert type(prim) is type(family.primitives_[0])
        assert _path_error(prim, q).max() < bound
        _, y = prim.rollout(0.001)
        assert np.linalg.norm(y[-1] - q) < 1e-3  # reaches the generalised goal


def test_generalization_reproduces_a_demonstration_at_its_own_query(family: SkillFamily
                                                                    ) -> None:
    # Linear LWR smooths a little: measured max path error over all 36 own queries 2.2 mm
    # (AL-DMP) and 7.5 mm (DMP, at a corner of the grid); the average is far worse (37 mm).
    for i in (7, 14, 21, 0, 35):
        prim = family.generalize(family.queries_[i])
        err = _path_error(prim, family.queries_[i]).max()
        assert err < (3e-3 if family.kind == "aldmp" else 1e-2)


def _leave_one_out(family: SkillFamily, method: Method) -> tuple[float, float]:
    """Mean path RMSE and mean via-point error [m] over the interior demonstrations."""
    fam = SkillFamily(family.primitives_, family.queries_, method=method)
    rmse, via = [], []
    for i in range(fam.n_demos):
        try:
            prim = fam.leave_one_out(i)
        except OutOfRegionError:
            continue  # a vertex of the others' hull: the family refuses to extrapolate
        e = _path_error(prim, fam.queries_[i])
        rmse.append(np.sqrt(np.mean(e**2)))
        via.append(e[100])
    assert len(rmse) == 28  # the 8 hull vertices of the jittered 6 x 6 grid are refused
    return float(np.mean(rmse)), float(np.mean(via))


def test_local_linear_generalises_better_than_the_weighted_average(family: SkillFamily
                                                                   ) -> None:
    lin, lin_via = _leave_one_out(family, "linear")
    avg, _ = _leave_one_out(family, "average")
    # Measured on this family (28 interior leave-one-out tests): AL-DMP 1.5 mm linear vs
    # 10.7 mm average; DMP 1.8 mm vs 10.8 mm.
    assert lin < 0.3 * avg
    assert lin < (2.5e-3 if family.kind == "aldmp" else 3e-3)
    if family.kind == "aldmp":
        assert lin_via < 3e-3


def test_query_outside_the_taught_region_is_refused(family: SkillFamily) -> None:
    with pytest.raises(OutOfRegionError) as info:
        family.generalize([0.7, 0.0])
    msg = str(info.value)
    assert "outside the taught region" in msg and "[0.7, 0.0]" in msg
    nearest = np.argsort(np.linalg.norm(family.queries_ - [0.7, 0.0], axis=1))[:3]
    for i in nearest:
        assert f"#{i + 1} at" in msg
    with pytest.raises(ShapeError):
        family.generalize([0.5, 0.0, 0.0])


def test_round_trip_through_json_is_exact(family: SkillFamily) -> None:
    d = family.to_dict()
    assert d["kind"] == "family" and d["primitive_kind"] == family.kind
    text = json.dumps(d)
    again = SkillFamily.from_dict(json.loads(text))
    assert json.dumps(again.to_dict()) == text
    q = np.array([0.5, 0.05])
    a, b = family.generalize(q), again.generalize(q)
    assert a.to_dict() == b.to_dict()
    # The stored demonstrations refit to the same primitives (the fit is deterministic).
    refit = SkillFamily.fit([(e["t"], e["y"]) for e in d["demos"]], d["queries"],
                            kind=family.kind, **{k: v for k, v in d["fit_options"].items()
                                                 if k not in ("n_weights", "n_speed_weights")})
    assert refit.primitives_[3].to_dict() == family.primitives_[3].to_dict()


def test_average_method_is_the_thesis_estimator(data: Data) -> None:
    G, demos = data
    fam = SkillFamily.fit(demos[:12], G[:12], kind="aldmp", method="average", n_weights=10,
                          n_speed_weights=8)
    q = G[:12].mean(axis=0)
    prim = fam.generalize(q)
    assert isinstance(prim, ALDMP)
    assert all(isinstance(p, ALDMP) for p in fam.primitives_)
    # (3.68): L and g are kernel-weighted averages of the demonstrated ones.
    L = np.array([p.length_ for p in fam.primitives_ if isinstance(p, ALDMP)])
    assert L.min() <= prim.length_ <= L.max()
    assert prim.weights_.shape == (10, 2) and prim.speed_weights_.shape == (8,)


def test_non_positive_linear_duration_falls_back_to_the_average() -> None:
    # 1-D queries; around q = 5 the linear fit follows the steep drop between q = 1 and 2 and
    # would give tau = 1 - 2 * 3 < 0.
    prims: list[Primitive] = [DMP(np.zeros((3, 1)), [0.0], [1.0], tau)
                              for tau in (5.0, 3.0, 1.0, 0.1)]
    fam = SkillFamily(prims, [[0.0], [1.0], [2.0], [10.0]], n_neighbors=4)
    prim = fam.generalize([5.0])
    assert isinstance(prim, DMP)
    assert 0.1 < prim.duration_ < 5.0


# ---- validation -----------------------------------------------------------------------------

def test_bad_input_raises_skills_errors(data: Data) -> None:
    G, demos = data
    with pytest.raises(ShapeError, match="one query per demonstration"):
        SkillFamily.fit(demos[:4], G[:3], kind="dmp")
    with pytest.raises(TooFewSamplesError, match="at least 2"):
        SkillFamily.fit(demos[:1], G[:1], kind="dmp")
    with pytest.raises(UnknownOptionError, match="'aldmp', 'dmp'"):
        SkillFamily.fit(demos[:3], G[:3], kind="promp")  # type: ignore[arg-type]
    with pytest.raises(UnknownOptionError, match="method"):
        SkillFamily.fit(demos[:3], G[:3], kind="dmp", method="cubic")  # type: ignore[arg-type]
    bad_q = G[:3].copy()
    bad_q[1, 0] = np.nan
    with pytest.raises(NonFiniteError):
        SkillFamily.fit(demos[:3], bad_q, kind="dmp")
    t, y = demos[1]
    with pytest.raises(ShapeError, match="n_dims = 2 like demonstration 0, got 3"):
        SkillFamily.fit([demos[0], (t, np.c_[y, y[:, 0]])], G[:2], kind="dmp")
    with pytest.raises(SkillsError, match="In demonstration 1"):
        SkillFamily.fit([demos[0], (t[::-1], y)], G[:2], kind="dmp")
    with pytest.raises(ShapeError, match="pair"):
        SkillFamily.fit([demos[0], t], G[:2], kind="dmp")  # type: ignore[list-item]
    fam = SkillFamily.fit(demos[:3], G[:3], kind="dmp")
    al = SkillFamily.fit(demos[:3], G[:3], kind="aldmp")
    with pytest.raises(SkillsError, match="all of class"):
        SkillFamily([fam.primitives_[0], al.primitives_[1]], G[:2])
    with pytest.raises(ShapeError, match="n_weights"):
        SkillFamily([fam.primitives_[0], DMP.fit(demos[1][0], demos[1][1], 7)], G[:2])
    with pytest.raises(ShapeError, match="index < 3"):
        fam.leave_one_out(3)
    with pytest.raises(SkillsError, match="kind 'family'"):
        SkillFamily.from_dict(fam.primitives_[0].to_dict())
