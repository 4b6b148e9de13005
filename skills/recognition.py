"""Skill recognition from forcing-term weights with a linear one-vs-one SVM (3.3.6, 4.4).

A fitted primitive becomes a feature vector through :func:`features_from_primitive`: its
forcing-term weights ``w = [w_1^T, ..., w_N^T]^T`` (3.64), i.e. ``weights_`` (N, d) flattened
row by row. For an AL-DMP these weights describe the spatial course only, so the feature does
not change when the same path is demonstrated at another speed (the speed weights ``v`` are
left out on purpose); for a standard DMP it does.

:class:`SkillRecognizer` standardises the features (``StandardScaler`` fitted on the training
set) and trains ``sklearn.svm.SVC(kernel="linear", decision_function_shape="ovo")`` as in the
thesis's experiment (4.4). Training is deterministic (libsvm's solver has no randomness when
probability estimates are off).

Confidence
----------
With C classes the one-vs-one SVM runs ``C (C - 1) / 2`` pairwise contests; the predicted
class is the one that wins most of them. :attr:`Prediction.confidence` is the fraction of the
``C - 1`` contests involving the predicted class that it won, in [0, 1] (1: it beat every
other class; with two classes it is always 1). :attr:`Prediction.margin` is the smallest
signed decision value of those contests, oriented towards the predicted class: > 0 when it won
all of them, >= 1 when the sample lies outside every margin band; it grades how clear the
decision was, also for two classes.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray
from sklearn.preprocessing import StandardScaler
from sklearn.svm import SVC

from .errors import NotFittedError, ShapeError, SkillsError, TooFewSamplesError
from .validation import check_array, check_positive

FloatArray = NDArray[np.float64]


class HasWeights(Protocol):
    """Anything with forcing-term weights (DMP, ALDMP, CartesianDMP)."""

    @property
    def weights_(self) -> FloatArray: ...


def features_from_primitive(primitive: HasWeights) -> FloatArray:
    """Feature vector of a fitted primitive: ``weights_`` (N, d) flattened row-wise, (N d,).

    For an :class:`~skills.aldmp.ALDMP` only the path weights are used, so the feature is
    independent of the demonstrated speed (3.3.6).
    """
    weights: Any = getattr(primitive, "weights_", None)
    if weights is None:
        raise ShapeError(f"Expected a fitted primitive with weights_, got "
                         f"{type(primitive).__name__}")
    w = check_array(weights, "primitive.weights_", 2)
    return w.ravel().copy()


def features_from_primitives(primitives: Sequence[HasWeights]) -> FloatArray:
    """Stack :func:`features_from_primitive` of several primitives, shape (n, N d)."""
    if len(primitives) == 0:
        raise TooFewSamplesError("Expected at least one primitive, got none")
    rows = [features_from_primitive(p) for p in primitives]
    sizes = {r.size for r in rows}
    if len(sizes) != 1:
        raise ShapeError(f"Expected primitives with the same number of weights, got feature "
                         f"sizes {sorted(sizes)}; fit them with the same n_weights and n_dims")
    return np.vstack(rows)


@dataclass(frozen=True)
class Prediction:
    """One recognised skill.

    Attributes
    ----------
    label : str
        Predicted class.
    confidence : float
        Fraction of the predicted class's one-vs-one contests that it won, in [0, 1].
    margin : float
        Smallest decision value of those contests, signed towards the predicted class.
    """

    label: str
    confidence: float
    margin: float


def _check_labels(labels: Sequence[str], n: int) -> list[str]:
    out = list(labels)
    if len(out) != n:
        raise ShapeError(f"Expected one label per feature row ({n}), got {len(out)} labels")
    bad = [x for x in out if not isinstance(x, str)]
    if bad:
        raise ShapeError(f"Expected labels to be strings, got {bad[0]!r} "
                         f"({type(bad[0]).__name__}); convert them with str()")
    if len(set(out)) < 2:
        raise TooFewSamplesError(f"Expected at least 2 distinct labels, got {sorted(set(out))}; "
                                 f"teach at least two kinds of skill")
    return out


class SkillRecognizer:
    """Linear one-vs-one SVM over standardised forcing-term weights (3.3.6, 4.4).

    Parameters
    ----------
    C : float
        SVM regularisation constant, > 0 (sklearn's ``C``; default 1.0).

    Attributes
    ----------
    classes_ : list of str
        Sorted class labels (after :meth:`fit`).
    n_features_ : int
        Length of a feature vector.
    """

    def __init__(self, *, C: float = 1.0) -> None:
        self.C = check_positive(C, "C")
        self._scaler: StandardScaler | None = None
        self._svc: SVC | None = None
        self._X: FloatArray | None = None
        self._labels: list[str] = []
        self.classes_: list[str] = []
        self.n_features_ = 0

    def fit(self, features: ArrayLike, labels: Sequence[str]) -> SkillRecognizer:
        """Train on feature rows (n, n_features) with one string label each; returns self."""
        X = check_array(features, "features", 2)
        y = _check_labels(labels, X.shape[0])
        self._scaler = StandardScaler().fit(X)
        self._svc = SVC(kernel="linear", C=self.C, decision_function_shape="ovo")
        self._svc.fit(self._scaler.transform(X), np.asarray(y))
        self._X, self._labels = X, y
        self.classes_ = [str(c) for c in self._svc.classes_]
        self.n_features_ = int(X.shape[1])
        return self

    def fit_primitives(self, primitives: Sequence[HasWeights], labels: Sequence[str]
                       ) -> SkillRecognizer:
        """Train on fitted primitives via :func:`features_from_primitives`; returns self."""
        return self.fit(features_from_primitives(primitives), labels)

    def _fitted(self) -> tuple[StandardScaler, SVC]:
        if self._scaler is None or self._svc is None:
            raise NotFittedError("Expected a trained SkillRecognizer, got an untrained one; "
                                 "call fit() first")
        return self._scaler, self._svc

    def predict(self, features: ArrayLike) -> list[Prediction]:
        """Recognise feature rows (n, n_features); one :class:`Prediction` per row."""
        scaler, svc = self._fitted()
        X = check_array(features, "features", 2, (None, self.n_features_))
        Xs = scaler.transform(X)
        labels = svc.predict(Xs)
        n_classes = len(self.classes_)
        dec = svc.decision_function(Xs).reshape(X.shape[0], -1)
        if n_classes == 2:
            # sklearn returns one column, positive for classes_[1].
            dec = -dec
        # Signed "towards class i" value of each contest (i, j), i < j, in libsvm's order.
        toward = np.full((X.shape[0], n_classes, n_classes), np.nan)
        k = 0
        for i in range(n_classes):
            for j in range(i + 1, n_classes):
                toward[:, i, j] = dec[:, k]
                toward[:, j, i] = -dec[:, k]
                k += 1
        index = {c: i for i, c in enumerate(self.classes_)}
        out = []
        for r, lab in enumerate(labels):
            c = index[str(lab)]
            row = np.delete(toward[r, c], c)
            out.append(Prediction(label=str(lab), confidence=float(np.mean(row > 0.0)),
                                  margin=float(row.min())))
        return out

    def predict_primitive(self, primitive: HasWeights) -> Prediction:
        """Recognise one fitted primitive."""
        return self.predict(features_from_primitive(primitive)[None, :])[0]

    def score(self, features: ArrayLike, labels: Sequence[str]) -> float:
        """Fraction of rows (n, n_features) whose predicted label equals ``labels``."""
        preds = self.predict(features)
        y = list(labels)
        if len(y) != len(preds):
            raise ShapeError(f"Expected one label per feature row ({len(preds)}), got {len(y)}")
        return float(np.mean([p.label == t for p, t in zip(preds, y, strict=True)]))

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form: the training features, labels and C (training is deterministic,
        so :meth:`from_dict` retrains to the same classifier)."""
        if self._X is None:
            raise NotFittedError("Expected a trained SkillRecognizer, got an untrained one; "
                                 "call fit() first")
        return {"kind": "skill_recognizer", "C": self.C, "features": self._X.tolist(),
                "labels": list(self._labels)}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> SkillRecognizer:
        """Inverse of :meth:`to_dict`."""
        if not isinstance(d, dict) or d.get("kind") != "skill_recognizer":
            got = d.get("kind") if isinstance(d, dict) else type(d).__name__
            raise SkillsError(f"Expected a dict with kind 'skill_recognizer', got {got!r}")
        return cls(C=d["C"]).fit(d["features"], d["labels"])
