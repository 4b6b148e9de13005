"""A recording with too little motion is refused by the prepare phase (so before any
overwrite question, for the console and the command line alike), saying how much to record."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from engine.demonstration import Demonstration
from engine.errors import BadInput
from engine.operations import teach
from engine.provenance import Provenance
from engine.store import Skill, SkillStore

PROV = Provenance("op", "cell", "2026-01-02T03:04:05Z", "teach")


def _one_press(n_motion: int, rest_s: float = 1.5, dt: float = 0.04) -> Demonstration:
    """A keyboard-guided recording: the arm at rest, ``n_motion`` samples of one press, rest."""
    n_rest = int(rest_s / dt)
    s = np.r_[np.zeros(n_rest), np.linspace(0.0, 0.02, n_motion), np.full(n_rest, 0.02)]
    t = dt * np.arange(s.size)
    return Demonstration.of_joints(t, np.stack([s, 0.5 * s, 0.0 * s + 0.1], axis=1),
                                   "capture 1")


@pytest.fixture
def store(tmp_path: Path) -> SkillStore:
    store = SkillStore(tmp_path / "store")
    store.put(Skill("reach", "joint_pose", {"q": [0.0] * 7}))          # the name exists
    return store


@pytest.mark.parametrize("kind, need", [("aldmp", 20), ("dmp", 20)])
def test_too_little_motion_says_how_much_to_record(store: SkillStore, kind: str,
                                                   need: int) -> None:
    demo = _one_press(6)
    options = teach.FitOptions(pauses="remove")
    with pytest.raises(BadInput) as info:
        teach.prepare_demonstration(store, "reach", kind, demo, provenance=PROV,
                                    options=options)
    text = str(info.value)
    assert f"too short to save as {kind}" in text and f"record at least {need} samples" in text
    assert "of standstill out" in text and "basis functions" not in text, text
    assert teach.min_samples(kind, options) == need
    assert store.get("reach").kind == "joint_pose"                      # nothing written


def test_the_same_recording_with_enough_motion_is_prepared(store: SkillStore) -> None:
    prepared = teach.prepare_demonstration(store, "reach", "dmp", _one_press(40),
                                           provenance=PROV,
                                           options=teach.FitOptions(pauses="remove"))
    assert prepared.existing is not None and prepared.existing.version == 1
    assert prepared.standstill_seconds > 2.0


def test_a_point_to_point_move_needs_two_samples_only(store: SkillStore) -> None:
    prepared = teach.prepare_demonstration(store, "reach", "ptp", _one_press(3),
                                           provenance=PROV,
                                           options=teach.FitOptions(pauses="remove"))
    assert prepared.skill.kind == "ptp"
