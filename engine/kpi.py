"""Run@Rate statistics of key performance indicators (thesis 4.1.3, Tables 4.3-4.4).

Measure states (:class:`engine.behaviours.library.flow.Measure`) write one journal entry of
kind ``kpi`` per measurement: ``{"name", "value", "lsl", "usl", "target", "unit", "binary",
"ok", "state"}``. This module turns the entries of many runs into, per KPI:

* the **success rate**: the share of measurements within ``[LSL, USL]`` (binary OK/NOK KPIs:
  the share of OK), in percent as in Table 4.4;
* the process mean ``mu`` and standard deviation ``sigma`` (the sample standard deviation,
  ``ddof = 1``, as process-capability studies estimate it from a sample);
* ``Cp = (USL - LSL) / (6 sigma)`` (4.1) and ``Cpk = min(USL - mu, mu - LSL) / (3 sigma)``
  (4.2); a process is confirmed when ``Cpk >= 1.33`` (the thesis cites [104]).

``Cp``/``Cpk`` are ``None`` (shown as "n/a", with the reason in ``KpiStats.capability_na``:
:func:`capability_na`) for binary KPIs, when a limit is missing, with fewer than two values,
or when ``sigma == 0`` (every value equal: capability is unbounded, which a JSON number cannot
say). The acceptance verdict per KPI (``KpiStats.verdict``) is ``confirmed`` when
``Cpk >= 1.33``, ``not confirmed`` below, ``n/a`` when Cpk is. Runs are summarised too: how
many ended ``finished`` and the cycle time (run duration) statistics, to compare with
Table 4.2.

Fig. 4.3's histogram has one bin rule, :func:`histogram_edges` (numpy's ``"auto"``, bounded,
extended to the limits), shared by ``cell kpi report --plot`` and the terminal histograms, and
:func:`expected_counts` of the fitted Gaussian per bin. The operator's report (which runs, the
text) is :mod:`engine.operations.kpi`.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .behaviours.journal import RunSummary, list_runs, read_journal
from .errors import BadInput
from .store import Database

#: Cpk needed to confirm a process (thesis 4.1.3.2, [104]).
CPK_REQUIRED = 1.33
#: Relative spread below which measurements count as identical (sigma = 0): floating-point
#: round-off of equal values must not report a Cp of 1e13.
SIGMA_ZERO = 1e-9


def process_capability(values: Sequence[float], lsl: float | None, usl: float | None
                       ) -> tuple[float, float, float | None, float | None]:
    """``(mu, sigma, Cp, Cpk)`` of measurements against their limits, (4.1) and (4.2).

    Parameters
    ----------
    values : sequence of float, length n >= 1
        Measurements.
    lsl, usl : float or None
        Lower and upper specification limits.

    Returns
    -------
    mu : float
        Sample mean.
    sigma : float
        Sample standard deviation (ddof = 1; 0 for one value, and 0 when below
        ``SIGMA_ZERO * max(|mu|, 1)``, i.e. round-off of identical values).
    cp, cpk : float or None
        (4.1), (4.2); None when a limit is missing, n < 2 or sigma = 0.
    """
    x = np.asarray(values, dtype=np.float64).reshape(-1)
    if x.size == 0:
        raise BadInput("Expected at least one measurement to compute process capability, "
                       "got none")
    if not np.all(np.isfinite(x)):
        raise BadInput("Expected finite measurements, got NaN or infinity")
    mu = float(np.mean(x))
    sigma = float(np.std(x, ddof=1)) if x.size > 1 else 0.0
    if sigma <= SIGMA_ZERO * max(abs(mu), 1.0):
        sigma = 0.0        # round-off of identical values: no spread to speak of
    if lsl is None or usl is None or x.size < 2 or sigma == 0.0:
        return mu, sigma, None, None
    if usl < lsl:
        raise BadInput(f"Expected LSL <= USL, got LSL {lsl} and USL {usl}")
    cp = (usl - lsl) / (6.0 * sigma)
    cpk = min(usl - mu, mu - lsl) / (3.0 * sigma)
    return mu, sigma, cp, cpk


def capability_na(binary: bool, n: int, sigma: float | None, lsl: float | None,
                  usl: float | None) -> str:
    """Why Cp and Cpk (4.1, 4.2) of a KPI are not numbers; "" when they are.

    Parameters
    ----------
    binary : bool
        An OK/NOK KPI.
    n : int
        Number of measurements.
    sigma : float or None
        Their standard deviation (as :func:`process_capability` gives it).
    lsl, usl : float or None
        Specification limits.
    """
    if binary:
        return "binary OK/NOK KPI: success rate only"
    missing = [name for name, v in (("LSL", lsl), ("USL", usl)) if v is None]
    if missing:
        return f"no {' and no '.join(missing)} given (the measure state's lsl/usl)"
    if n < 2:
        return f"needs at least 2 values, got {n}"
    if sigma is None or sigma == 0.0:
        return f"sigma = 0: all {n} values are equal (no spread to estimate)"
    return ""


@dataclass(frozen=True)
class KpiStats:
    """Run@Rate statistics of one KPI (one column of Table 4.4).

    ``capability_na`` says why ``cp``/``cpk`` are None ("" when they are numbers);
    ``nok_reasons`` are the distinct reasons journalled with NOK measurements (a measuring
    station's "missed the seat by 1.2 mm"), oldest first.
    """

    name: str
    unit: str
    binary: bool
    n: int
    n_ok: int
    success_rate: float
    lsl: float | None
    usl: float | None
    target: float | None
    mean: float | None
    std: float | None
    cp: float | None
    cpk: float | None
    values: tuple[float, ...] = field(default=(), repr=False)
    capability_na: str = ""
    nok_reasons: tuple[str, ...] = ()

    @property
    def capable(self) -> bool | None:
        """Cpk >= 1.33 (None when Cpk is undefined)."""
        return None if self.cpk is None else self.cpk >= CPK_REQUIRED

    @property
    def verdict(self) -> str:
        """``confirmed`` (Cpk >= 1.33), ``not confirmed``, or ``n/a`` (no Cpk)."""
        capable = self.capable
        return "n/a" if capable is None else ("confirmed" if capable else "not confirmed")

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON types."""
        return {"name": self.name, "unit": self.unit, "binary": self.binary, "n": self.n,
                "n_ok": self.n_ok, "success_rate": self.success_rate, "lsl": self.lsl,
                "usl": self.usl, "target": self.target, "mean": self.mean, "std": self.std,
                "cp": self.cp, "cpk": self.cpk, "capable": self.capable,
                "verdict": self.verdict, "capability_na": self.capability_na,
                "nok_reasons": list(self.nok_reasons), "values": list(self.values)}


def _opt(v: Any) -> float | None:
    return None if v is None else float(v)


def assembly_order(runs: Iterable[Sequence[Mapping[str, Any]]]) -> list[str]:
    """KPI names in the order the assembly measures them, from each run's ``kpi`` entries in
    journal order (Table 4.4 lists its KPIs so).

    A KPI comes after every KPI measured before it in some run; runs that skip a state (a NOK
    branch) or end early do not reorder the others. Names no run orders (contradicting runs, as
    when a behaviour was changed) keep alphabetical order among themselves.
    """
    before: dict[str, set[str]] = {}
    for records in runs:
        seen: list[str] = []
        for rec in records:
            name = rec.get("name")
            if not isinstance(name, str) or "value" not in rec:
                continue
            before.setdefault(name, set()).update(n for n in seen if n != name)
            if name not in seen:
                seen.append(name)
    return sorted(before, key=lambda n: (len(before[n]), n))


def kpi_statistics(records: Iterable[Mapping[str, Any]], order: Sequence[str] | None = None
                   ) -> list[KpiStats]:
    """Statistics per KPI name from ``kpi`` journal entries (any order).

    The limits, unit and target of a KPI are taken from its latest record (a behaviour that
    changed its limits reports against the current ones). The KPIs come in ``order`` (names
    it lacks after it, by name); without one, by name.
    """
    groups: dict[str, list[Mapping[str, Any]]] = {}
    for rec in records:
        name = rec.get("name")
        if not isinstance(name, str) or "value" not in rec:
            continue
        groups.setdefault(name, []).append(rec)
    rank = {name: i for i, name in enumerate(order or ())}
    out: list[KpiStats] = []
    for name in sorted(groups, key=lambda n: (rank.get(n, len(rank)), n)):
        recs = groups[name]
        last = recs[-1]
        binary = bool(last.get("binary", False))
        lsl, usl = _opt(last.get("lsl")), _opt(last.get("usl"))
        values = [float(r["value"]) for r in recs]
        if binary:
            oks = [bool(r.get("ok", r["value"] >= 0.5)) for r in recs]
        else:
            oks = [(lsl is None or v >= lsl) and (usl is None or v <= usl)
                   and not r.get("reason") for v, r in zip(values, recs, strict=True)]
        n_ok = sum(oks)
        if binary:
            mean = std = cp = cpk = None
        else:
            mean, std, cp, cpk = process_capability(values, lsl, usl)
        reasons = tuple(dict.fromkeys(str(r["reason"]) for r in recs if r.get("reason")))
        out.append(KpiStats(name=name, unit=str(last.get("unit") or ""), binary=binary,
                            n=len(values), n_ok=n_ok, success_rate=100.0 * n_ok / len(values),
                            lsl=lsl, usl=usl, target=_opt(last.get("target")), mean=mean,
                            std=std, cp=cp, cpk=cpk, values=tuple(values),
                            capability_na=capability_na(binary, len(values), std, lsl, usl),
                            nok_reasons=reasons))
    return out


@dataclass(frozen=True)
class RunSample:
    """What the report needs of one run: its id, behaviour, end status, duration and KPIs.

    Attributes
    ----------
    run_id : str
    behaviour : str
    status : str
        ``finished`` for a run that reached its success outcome; anything else counts as not
        successful (``failed``, ``aborted``, ``interrupted``, ...).
    duration : float or None
        Cycle time [s] of cell clock (None when unknown).
    kpis : list of dict
        Its ``kpi`` journal entries.
    """

    run_id: str
    behaviour: str
    status: str
    duration: float | None
    kpis: list[dict[str, Any]] = field(default_factory=list)


@dataclass(frozen=True)
class RunAtRate:
    """A Run@Rate report over a set of runs."""

    runs: int
    finished: int
    behaviours: tuple[str, ...]
    cycle_mean: float | None
    cycle_std: float | None
    cycle_min: float | None
    cycle_max: float | None
    kpis: list[KpiStats]

    @property
    def run_success_rate(self) -> float | None:
        """Percent of runs that finished (None without runs)."""
        return None if self.runs == 0 else 100.0 * self.finished / self.runs

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON types."""
        return {"runs": self.runs, "finished": self.finished,
                "run_success_rate": self.run_success_rate, "behaviours": list(self.behaviours),
                "cycle_time": {"mean": self.cycle_mean, "std": self.cycle_std,
                               "min": self.cycle_min, "max": self.cycle_max},
                "kpis": [k.to_dict() for k in self.kpis]}


def run_at_rate(runs: Iterable[RunSample]) -> RunAtRate:
    """Summarise runs: run success, cycle times, and :func:`kpi_statistics` of their KPIs."""
    samples = list(runs)
    durations = [r.duration for r in samples
                 if r.duration is not None and r.status == "finished"
                 and math.isfinite(r.duration)]
    d = np.asarray(durations, dtype=np.float64)
    return RunAtRate(
        runs=len(samples), finished=sum(r.status == "finished" for r in samples),
        behaviours=tuple(sorted({r.behaviour for r in samples})),
        cycle_mean=float(d.mean()) if d.size else None,
        cycle_std=float(d.std(ddof=1)) if d.size > 1 else (0.0 if d.size else None),
        cycle_min=float(d.min()) if d.size else None,
        cycle_max=float(d.max()) if d.size else None,
        kpis=kpi_statistics((k for r in samples for k in r.kpis),
                            assembly_order(r.kpis for r in samples)))


#: Run outcomes that count as unsuccessful even when the run status is ``finished``.
FAILURE_OUTCOMES = ("failed", "aborted", "preempted", "error")


def _cycle_time(entries: list[dict[str, Any]]) -> float | None:
    """Cell time from ``run_started`` (else the first entry) to ``run_ended`` (else None)."""
    ts = [float(e["t"]) for e in entries if isinstance(e.get("t"), int | float)]
    start = [float(e["t"]) for e in entries if e.get("kind") == "run_started"]
    end = [float(e["t"]) for e in entries if e.get("kind") == "run_ended"]
    if not end or not ts:
        return None
    return end[-1] - (start[0] if start else min(ts))


def run_sample(db: Database, summary: RunSummary) -> RunSample:
    """What the report needs of one listed run (:func:`engine.behaviours.journal.list_runs`).

    A run counts as ``finished`` when its status is ``finished`` and its outcome is not one of
    :data:`FAILURE_OUTCOMES` (a behaviour that ends in its ``failed`` outcome finished, but
    did not assemble). Its cycle time is the cell-clock time from ``run_started`` (or its
    first journal entry) to ``run_ended``; None for a run that did not end.
    """
    entries = read_journal(db, summary.run)
    ok = summary.status == "finished" and summary.outcome not in FAILURE_OUTCOMES
    status = "finished" if ok else (summary.status if summary.status != "finished"
                                    else summary.outcome)
    kpis = [{k: v for k, v in e.items() if k not in ("seq", "kind", "wall")}
            for e in entries if e.get("kind") == "kpi"]
    return RunSample(summary.run, summary.behaviour, status, _cycle_time(entries), kpis)


def run_samples(db: Database, *, behaviour: str | None = None, last: int | None = None
                ) -> list[RunSample]:
    """Runs from the store's journals (:mod:`engine.behaviours.journal`), oldest first, each as
    :func:`run_sample` reads it; ``last`` keeps only the most recent runs (running ones
    included: :func:`engine.operations.kpi.select_runs` is the operator's selection)."""
    return [run_sample(db, s) for s in list_runs(db, behaviour=behaviour, limit=last)]


def gaussian_density(x: Sequence[float] | np.ndarray, mu: float, sigma: float) -> np.ndarray:
    """Normal density N(mu, sigma^2) at ``x`` (the red curve of Fig. 4.3)."""
    xs = np.asarray(x, dtype=np.float64)
    return np.exp(-0.5 * ((xs - mu) / sigma) ** 2) / (sigma * math.sqrt(2.0 * math.pi))


def expected_counts(edges: Sequence[float] | np.ndarray, n: int, mu: float, sigma: float
                    ) -> np.ndarray:
    """Counts the fitted Gaussian N(mu, sigma^2) expects in each bin of ``n`` measurements.

    Parameters
    ----------
    edges : array-like, shape (n_bins + 1,)
        Increasing bin edges.
    n : int
        Number of measurements.
    mu, sigma : float
        Mean and standard deviation (sigma > 0).

    Returns
    -------
    counts : array, shape (n_bins,)
        ``n * (Phi((b - mu) / sigma) - Phi((a - mu) / sigma))`` for each bin ``[a, b)``.
    """
    z = (np.asarray(edges, dtype=np.float64) - mu) / (sigma * math.sqrt(2.0))
    cdf = 0.5 * (1.0 + np.array([math.erf(v) for v in z]))
    return n * np.diff(cdf)


#: Bins over the measured range, whatever numpy's rule says (Fig. 4.3 with n = 40 gets 7).
MIN_DATA_BINS, MAX_DATA_BINS = 3, 15
#: Bins in all, the ones added to reach LSL and USL included.
MAX_BINS = 30


def histogram_edges(values: Sequence[float] | np.ndarray, lsl: float | None = None,
                    usl: float | None = None) -> np.ndarray:
    """Bin edges of a KPI's histogram (Fig. 4.3), the same for the plot and the terminal.

    The measured range is cut into the number of bins numpy's ``"auto"`` rule gives (the
    larger of the Sturges and Freedman-Diaconis counts: 7 for 40 normal values), bounded to
    [:data:`MIN_DATA_BINS`, :data:`MAX_DATA_BINS`]; bins of the same width are then added
    below and above until LSL and USL lie inside (at most :data:`MAX_BINS` in all: limits
    further out than that stay outside). Identical values get one bin a tenth of the
    tolerance wide (1 unit without both limits) around them.

    Parameters
    ----------
    values : array-like, shape (n,), n >= 1
        Finite measurements.
    lsl, usl : float or None
        Specification limits.

    Returns
    -------
    edges : array, shape (n_bins + 1,)
        Increasing, equally spaced.
    """
    x = np.asarray(values, dtype=np.float64).reshape(-1)
    if x.size == 0 or not np.all(np.isfinite(x)):
        raise BadInput(f"Expected at least one finite measurement to bin, got {x.size} values"
                       + (" with NaN or infinity" if x.size else ""))
    lo, hi = float(x.min()), float(x.max())
    limits = [float(v) for v in (lsl, usl) if v is not None]
    if hi - lo <= SIGMA_ZERO * max(abs(lo), 1.0):
        span = max(limits) - min(limits) if len(limits) == 2 else 0.0
        width = span / 10.0 if span > 0.0 else 1.0
        lo, hi, n_data = lo - 0.5 * width, lo + 0.5 * width, 1
    else:
        n_data = len(np.histogram_bin_edges(x, bins="auto")) - 1
        n_data = min(max(n_data, MIN_DATA_BINS), MAX_DATA_BINS)
        width = (hi - lo) / n_data
    need_below = math.ceil((lo - min(limits + [lo])) / width - 1e-9)
    need_above = math.ceil((max(limits + [hi]) - hi) / width - 1e-9)
    spare = MAX_BINS - n_data
    below = min(need_below, spare - min(need_above, spare // 2))
    above = min(need_above, spare - below)
    edges = lo + width * np.arange(-below, n_data + above + 1, dtype=np.float64)
    edges[below], edges[below + n_data] = lo, hi      # no value lost to round-off
    if limits and below == need_below:
        edges[0] = min(edges[0], min(limits))         # nor a limit a hair outside
    if limits and above == need_above:
        edges[-1] = max(edges[-1], max(limits))
    return edges
