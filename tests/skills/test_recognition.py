"""Skill recognition from forcing-term weights (3.3.6, 4.4)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from sklearn.svm import SVC

from skills.aldmp import ALDMP
from skills.dmp import DMP
from skills.errors import NotFittedError, ShapeError, TooFewSamplesError
from skills.ptp import minimum_jerk
from skills.recognition import (
    SkillRecognizer,
    features_from_primitive,
    features_from_primitives,
)

# ---- the thesis's recognition set (4.4), scaled down ---------------------------------------
# Five classes of planar reaches; class c ends at x = 0.3 + 0.1 c, the final y and the bow of
# the path are random. Original timing: minimum jerk over 1 s. Warped test timing: the thesis's
# speed factor 2 (t + 1) exp((t + 1)^2 - 2) = d/dt exp((t + 1)^2 - 2), i.e. the time map
# phi(t) = (exp((t + 1)^2 - 2) - e^-1) / (e^2 - e^-1).


def _warp(u: np.ndarray) -> np.ndarray:
    return (np.exp((u + 1) ** 2 - 2) - np.exp(-1)) / (np.exp(2) - np.exp(-1))


def _reach(c: int, y_goal: float, bow: float, warped: bool) -> tuple[np.ndarray, np.ndarray]:
    t = np.linspace(0.0, 1.0, 201)
    p = minimum_jerk([0.0], [1.0], 1.0, _warp(t) if warped else t).y[:, 0]
    g = np.array([0.3 + 0.1 * c, y_goal])
    n = np.array([-g[1], g[0]]) / np.linalg.norm(g)
    return t, p[:, None] * g + (4 * p * (1 - p) * bow)[:, None] * n


def _dataset(kind: type[ALDMP] | type[DMP], n_per_class: int = 30
             ) -> tuple[np.ndarray, np.ndarray, list[str], np.ndarray, np.ndarray]:
    rng = np.random.default_rng(0)
    items = [(c, rng.uniform(-0.2, 0.2), rng.uniform(0.05, 0.1))
             for c in range(5) for _ in range(n_per_class)]
    F = features_from_primitives([kind.fit(*_reach(c, yg, b, False), 20) for c, yg, b in items])
    Fw = features_from_primitives([kind.fit(*_reach(c, yg, b, True), 20) for c, yg, b in items])
    labels = [f"reach-{c}" for c, _, _ in items]
    order = rng.permutation(len(items))
    n_train = len(items) // 5
    return F, Fw, labels, order[:n_train], order[n_train:]


@pytest.fixture(scope="module")
def aldmp_set() -> tuple[np.ndarray, np.ndarray, list[str], np.ndarray, np.ndarray]:
    return _dataset(ALDMP)


@pytest.fixture(scope="module")
def dmp_set() -> tuple[np.ndarray, np.ndarray, list[str], np.ndarray, np.ndarray]:
    return _dataset(DMP)


def _accuracy(rec: SkillRecognizer, F: np.ndarray, labels: list[str], idx: np.ndarray
              ) -> float:
    return rec.score(F[idx], [labels[i] for i in idx])


# ---- features -------------------------------------------------------------------------------

def test_features_are_the_flattened_forcing_weights() -> None:
    t, y = _reach(2, 0.1, 0.08, False)
    for prim in (ALDMP.fit(t, y, 20, 15), DMP.fit(t, y, 20)):
        f = features_from_primitive(prim)
        assert f.shape == (40,)
        np.testing.assert_array_equal(f, prim.weights_.ravel())  # w = [w_1^T ... w_N^T]^T
    with pytest.raises(ShapeError, match="same number of weights"):
        features_from_primitives([DMP.fit(t, y, 20), DMP.fit(t, y, 10)])
    with pytest.raises(ShapeError):
        features_from_primitive(object())  # type: ignore[arg-type]


def test_aldmp_features_do_not_depend_on_speed() -> None:
    a = features_from_primitive(ALDMP.fit(*_reach(1, -0.1, 0.07, False), 20))
    b = features_from_primitive(ALDMP.fit(*_reach(1, -0.1, 0.07, True), 20))
    c = features_from_primitive(DMP.fit(*_reach(1, -0.1, 0.07, False), 20))
    d = features_from_primitive(DMP.fit(*_reach(1, -0.1, 0.07, True), 20))
    rel = np.linalg.norm(a - b) / np.linalg.norm(a)
    assert rel < 0.05 < np.linalg.norm(c - d) / np.linalg.norm(c)


# ---- recognition ----------------------------------------------------------------------------

def test_recognises_original_and_warped_reaches_with_aldmp_features(aldmp_set: tuple) -> None:
    F, Fw, labels, train, test = aldmp_set
    rec = SkillRecognizer().fit(F[train], [labels[i] for i in train])
    assert rec.classes_ == [f"reach-{c}" for c in range(5)]
    assert _accuracy(rec, F, labels, test) >= 0.95  # measured 100 %
    assert _accuracy(rec, Fw, labels, test) >= 0.95  # measured 100 %
    for p in rec.predict(Fw[test]):
        assert 0.0 <= p.confidence <= 1.0


def test_dmp_features_fail_on_warped_reaches(dmp_set: tuple) -> None:
    # Thesis Fig. 4.20: DMP weights change with the timing law (measured: 100 % original,
    # 23 % warped on this set; 19.6 % on the full 805-trajectory replica).
    F, Fw, labels, train, test = dmp_set
    rec = SkillRecognizer().fit(F[train], [labels[i] for i in train])
    assert _accuracy(rec, F, labels, test) >= 0.95
    assert _accuracy(rec, Fw, labels, test) < 0.6


def test_confidence_is_the_fraction_of_won_contests(aldmp_set: tuple) -> None:
    F, _, labels, train, _ = aldmp_set
    rng = np.random.default_rng(2)
    X = F[train] + rng.normal(scale=0.5 * F[train].std(axis=0), size=F[train].shape)
    y = [labels[i] for i in train]
    rec = SkillRecognizer().fit(X, y)
    probe = F + rng.normal(scale=2.0 * F.std(axis=0), size=F.shape)  # hard, noisy queries
    preds = rec.predict(probe)
    # Independent reference: sklearn's own one-vs-one votes on the same standardisation.
    mu, sd = X.mean(axis=0), X.std(axis=0)
    svc = SVC(kernel="linear", decision_function_shape="ovo").fit((X - mu) / sd, y)
    Z = (probe - mu) / sd
    dec = svc.decision_function(Z)
    pairs = [(i, j) for i in range(5) for j in range(i + 1, 5)]
    for r, p in enumerate(preds):
        c = rec.classes_.index(p.label)
        won = [(dec[r, k] > 0) == (i == c) for k, (i, j) in enumerate(pairs) if c in (i, j)]
        assert p.confidence == pytest.approx(np.mean(won))
        assert (p.margin > 0) == (p.confidence == 1.0)
    assert [p.label for p in preds] == list(svc.predict(Z))
    assert min(p.confidence for p in preds) < 1.0  # the probes do reach ambiguous regions


def test_two_classes_and_primitives_interface() -> None:
    prims = [DMP.fit(*_reach(c, yg, 0.07, False), 10) for c in (0, 4) for yg in (-0.1, 0, 0.1)]
    rec = SkillRecognizer(C=10.0).fit_primitives(prims, ["near"] * 3 + ["far"] * 3)
    p = rec.predict_primitive(DMP.fit(*_reach(4, 0.05, 0.07, False), 10))
    assert p.label == "far" and p.confidence == 1.0 and p.margin > 0.0


def test_round_trip_through_json_predicts_the_same(aldmp_set: tuple) -> None:
    F, Fw, labels, train, test = aldmp_set
    rec = SkillRecognizer().fit(F[train], [labels[i] for i in train])
    again = SkillRecognizer.from_dict(json.loads(json.dumps(rec.to_dict())))
    assert again.to_dict() == rec.to_dict()
    assert again.predict(Fw[test]) == rec.predict(Fw[test])


def test_bad_input_raises_skills_errors() -> None:
    X = np.random.default_rng(3).normal(size=(6, 4))
    rec = SkillRecognizer()
    with pytest.raises(NotFittedError, match="fit"):
        rec.predict(X)
    with pytest.raises(NotFittedError):
        rec.to_dict()
    with pytest.raises(ShapeError, match="one label per feature row"):
        rec.fit(X, ["a", "b"])
    with pytest.raises(ShapeError, match="strings"):
        rec.fit(X, [0, 1, 0, 1, 0, 1])  # type: ignore[list-item]
    with pytest.raises(TooFewSamplesError, match="2 distinct labels"):
        rec.fit(X, ["a"] * 6)
    rec.fit(X, ["a", "b"] * 3)
    with pytest.raises(ShapeError, match=r"\(n, 4\)"):
        rec.predict(X[:, :3])
    with pytest.raises(ValueError, match="finite"):
        rec.predict(np.full((1, 4), np.nan))
