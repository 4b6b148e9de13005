"""Figures of a reconfiguration in the simulated cell (matplotlib, Agg backend).

* :func:`plot_torques`: joint torques during a push (solid) and the datasheet limits (dashed),
  as in thesis Fig. 2.5d, with the carriage position below.
* :func:`plot_leg_lengths`: each released hexapod's six leg lengths along its carry with the
  leg-length limits (dashed), as in Fig. 3.4b/d.

Both draw a recorded :class:`engine.capabilities.MotionTelemetry` (its limits included).
"""

from __future__ import annotations

from pathlib import Path

from engine.capabilities import MotionTelemetry


def _pyplot():  # type: ignore[no-untyped-def]
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_torques(tel: MotionTelemetry, path: str | Path,
                 title: str = "Joint torques during the rail push") -> Path:
    """PNG of the recorded torques (7 panels), their limits and the carriage position."""
    plt = _pyplot()
    t = tel.t
    tau = tel.tau.reshape(-1, 7)
    effort = tel.tau_limit
    fig, axes = plt.subplots(4, 2, figsize=(9, 8), sharex=True)
    for j in range(7):
        ax = axes.flat[j]
        ax.plot(t, tau[:, j], color="tab:blue", lw=1.2)
        for s in (-1, 1):
            ax.axhline(s * effort[j], color="k", ls="--", lw=0.8)
        ax.set_ylabel(f"tau{j + 1} [N m]")
        ax.set_ylim(-1.15 * effort[j], 1.15 * effort[j])
    ax = axes.flat[7]
    ax.plot(t, tel.rail, color="tab:green")
    ax.set_ylabel("carriage [m]")
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.suptitle(title)
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return out


def plot_leg_lengths(tel: MotionTelemetry, path: str | Path) -> Path:
    """PNG with one panel per hexapod: six leg lengths against time and the limits."""
    plt = _pyplot()
    names = sorted(tel.legs)
    fig, axes = plt.subplots(max(len(names), 1), 1, figsize=(7, 2.4 * max(len(names), 1)),
                             squeeze=False)
    for ax, name in zip(axes[:, 0], names, strict=False):
        t = tel.leg_t[name]
        legs = tel.legs[name]
        for k in range(legs.shape[1]):
            ax.plot(t, legs[:, k], lw=1.0, label=f"leg {k + 1}")
        lo, hi = tel.leg_limits[name]
        ax.axhline(lo, color="k", ls="--", lw=0.8)
        ax.axhline(hi, color="k", ls="--", lw=0.8)
        ax.set_ylabel(f"{name} legs [m]")
        ax.set_xlabel("t [s]")
    axes[0, 0].legend(ncol=6, fontsize=7, loc="upper center")
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return out
