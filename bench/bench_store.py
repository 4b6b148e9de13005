"""Benchmark of the skill store (issue 4): get / put / names with 1,000 and 5,000 skills.

Each skill is a realistic 7-DoF AL-DMP with 50 path and 50 speed weights (about 8 KB of
JSON): one AL-DMP is fitted to a synthetic demonstration and its weights are perturbed per
skill. Run with::

    .venv/bin/python bench/bench_store.py [--sizes 1000 5000] [--repeat 50] [--quick]
                                          [--no-fail] [--out RESULT.json]

It exits with status 1 when a median at 1,000 skills misses its target (``--no-fail``: never).

Figures (median and 95th percentile, milliseconds):

* ``get``   — ``SkillStore.get(name)`` of a random name, warm (this process read the index);
* ``get cold`` — the same right after another writer replaced the index (re-parse);
* ``put``   — overwrite of a random skill with ``expected_version`` (lock, validation with
  ``ALDMP.from_dict``, blob, history and index written and fsynced);
* ``names`` — ``SkillStore.names()`` warm, and ``names cold`` after another writer.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from engine.store import Skill, SkillStore
from skills.aldmp import ALDMP

TARGETS_MS = {"get": 2.0, "put": 100.0, "names": 20.0}


def template_payload() -> dict[str, Any]:
    """``ALDMP.to_dict()`` of a 7-DoF AL-DMP with 50 + 50 weights fitted to a smooth motion."""
    t = np.linspace(0.0, 3.0, 600)
    u = t / 3.0
    s = 10 * u**3 - 15 * u**4 + 6 * u**5
    y = np.stack([0.3 * (j + 1) * s + 0.05 * np.sin(2 * np.pi * s * (j + 1) / 3)
                  for j in range(7)], axis=1)
    return ALDMP.fit(t, y, n_weights=50, n_speed_weights=50).to_dict()


def payload_like(template: dict[str, Any], rng: np.random.Generator) -> dict[str, Any]:
    """Copy of ``template`` with randomly perturbed weights (full float precision)."""
    d = dict(template)
    w = np.asarray(template["weights"])
    d["weights"] = (w * (1.0 + 0.01 * rng.standard_normal(w.shape))).tolist()
    sw = np.asarray(template["speed_weights"])
    d["speed_weights"] = (sw * (1.0 + 0.01 * rng.standard_normal(sw.shape))).tolist()
    return d


def timed(fn: Callable[[], object], repeat: int) -> list[float]:
    """Wall-clock times of ``repeat`` calls, in milliseconds."""
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        out.append((time.perf_counter() - t0) * 1e3)
    return out


def stats(ms: list[float]) -> tuple[float, float]:
    """Median and 95th percentile."""
    return statistics.median(ms), float(np.percentile(ms, 95))


def run_size(n: int, repeat: int, rng: np.random.Generator, template: dict[str, Any]
             ) -> dict[str, tuple[float, float]]:
    """All figures for a store of ``n`` skills."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "store"
        store = SkillStore(path)
        skills = [Skill(f"skill_{i:05d}", "aldmp", payload_like(template, rng))
                  for i in range(n)]
        store.put_many(skills)
        names = store.names()
        other = SkillStore(path)        # a second writer, as another process would be
        res: dict[str, tuple[float, float]] = {}

        store.get(names[0])
        res["get"] = stats(timed(lambda: store.get(names[int(rng.integers(n))]), repeat * 4))

        def cold_get() -> None:
            name = names[int(rng.integers(n))]
            other.put(Skill(name, "aldmp", payload_like(template, rng)),
                      expected_version=other.get(name).version)
            t0 = time.perf_counter()
            store.get(names[int(rng.integers(n))])
            cold.append((time.perf_counter() - t0) * 1e3)

        cold: list[float] = []
        for _ in range(max(5, repeat // 5)):
            cold_get()
        res["get cold"] = stats(cold)

        def put() -> None:
            name = names[int(rng.integers(n))]
            version = store.get(name).version
            store.put(Skill(name, "aldmp", payload_like(template, rng)),
                      expected_version=version)

        puts: list[float] = []
        for _ in range(repeat):
            name = names[int(rng.integers(n))]
            version = store.get(name).version
            skill = Skill(name, "aldmp", payload_like(template, rng))
            t0 = time.perf_counter()
            store.put(skill, expected_version=version)
            puts.append((time.perf_counter() - t0) * 1e3)
        res["put"] = stats(puts)

        store.names()
        res["names"] = stats(timed(store.names, repeat))
        cold = []
        for _ in range(max(5, repeat // 5)):
            name = names[int(rng.integers(n))]
            other.put(Skill(name, "aldmp", payload_like(template, rng)),
                      expected_version=other.get(name).version)
            t0 = time.perf_counter()
            store.names()
            cold.append((time.perf_counter() - t0) * 1e3)
        res["names cold"] = stats(cold)
        res["index MB"] = (sum(p.stat().st_size for p in (path / "skills.current")
                                   .glob("*.json")) / 1e6, 0.0)
        return res


def main() -> int:
    """Print the table; return the exit status."""
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[1000, 5000])
    parser.add_argument("--repeat", type=int, default=50)
    parser.add_argument("--quick", action="store_true", help="small sizes (a smoke run)")
    parser.add_argument("--no-fail", action="store_true", help="always exit 0")
    parser.add_argument("--out", type=Path, default=None, help="also write the figures as JSON")
    args = parser.parse_args()
    sizes, repeat = ([100, 500], 5) if args.quick else (args.sizes, args.repeat)
    rng = np.random.default_rng(0)
    template = template_payload()
    results = {n: run_size(n, repeat, rng, template) for n in sizes}
    rows = ["get", "get cold", "put", "names", "names cold"]
    head = f"{'operation':<12}" + "".join(f"{f'{n} skills (med / p95 ms)':>28}" for n in sizes)
    print(head)
    print("-" * len(head))
    for row in rows:
        cells = "".join(f"{results[n][row][0]:>17.2f} / {results[n][row][1]:>8.2f}"
                        for n in sizes)
        target = TARGETS_MS.get(row) if row in TARGETS_MS else None
        print(f"{row:<12}{cells}" + (f"   target <= {target:g} ms" if target else ""))
    print(f"{'index MB':<12}" + "".join(f"{results[n]['index MB'][0]:>28.2f}" for n in sizes))
    print("(cold = right after another process replaced the index, so it is parsed again)")
    judged = 1000 if 1000 in results else max(sizes)
    failed = [f"{op} {results[judged][op][0]:.2f} ms > {limit:g} ms"
              for op, limit in TARGETS_MS.items() if results[judged][op][0] > limit]
    print(f"goals at {judged} skills: " + ("PASS" if not failed else "FAIL: " + "; ".join(failed)))
    if args.out is not None:
        args.out.write_text(json.dumps({"sizes": sizes, "targets_ms": TARGETS_MS, "results": {
            str(n): {k: {"median": v[0], "p95": v[1]} for k, v in r.items()}
            for n, r in results.items()}, "failed": failed}, indent=2))
    return 1 if failed and not args.no_fail else 0


if __name__ == "__main__":
    sys.exit(main())
