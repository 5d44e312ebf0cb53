"""``cycles.png``: knee and hip flexion over the normalised gait cycle, mean ± sd per side, events marked."""

from __future__ import annotations

import io
import math

import numpy as np

_COLOURS = {"left": "tab:blue", "right": "tab:red"}
_TITLES = {"knee_flexion_deg": "knee flexion", "hip_flexion_deg": "hip flexion"}


def cycles_figure_png(doc: dict, dpi: int = 80) -> bytes:
    """The PNG bytes of the cycle figure of a ``gait.json`` document.

    Each panel shows one angle per side as the mean curve with a ± sd band over 0-100 % of the
    cycle (heel strike at 0 and 100 %); a dashed vertical line marks the side's mean toe off
    (stance %), a dotted one the other leg's heel strike (step time over stride time).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x = np.arange(101)
    fig, axes = plt.subplots(1, 2, figsize=(8, 3.2), dpi=dpi)
    for ax, name in zip(axes, ("knee_flexion_deg", "hip_flexion_deg")):
        for side, colour in _COLOURS.items():
            c = doc["curves"][side][name]
            if not c["mean"]:
                continue
            m = np.array([np.nan if v is None else v for v in c["mean"]], float)
            sd = np.array([np.nan if v is None else v for v in c["sd"]], float)
            n = doc["summary"][side]["cycles"]
            ax.plot(x, m, color=colour, lw=1.5, label=f"{side} ({n} cycle{'s' if n != 1 else ''})")
            ax.fill_between(x, m - sd, m + sd, color=colour, alpha=0.2, lw=0)
            s = doc["summary"][side]
            if s["stance_pct"] is not None:
                ax.axvline(s["stance_pct"], color=colour, ls="--", lw=1)
            other = "left" if side == "right" else "right"
            step, stride = doc["summary"][other]["step_time_s"], s["stride_time_s"]
            if step is not None and stride and math.isfinite(step):
                ax.axvline(100.0 * (1.0 - step / stride), color=colour, ls=":", lw=1)
        ax.set_title(_TITLES[name], fontsize=10)
        ax.set_xlabel("% of gait cycle (heel strike to heel strike)", fontsize=8)
        ax.set_ylabel("degrees (flexion +)", fontsize=8)
        ax.set_xlim(0, 100)
        ax.tick_params(labelsize=8)
        ax.grid(alpha=0.3)
    if axes[0].get_legend_handles_labels()[0]:
        axes[0].legend(fontsize=7, loc="upper left")
    else:
        for ax in axes:
            ax.text(50, 0.5, "no complete gait cycle", ha="center", va="center", fontsize=9,
                    transform=ax.get_xaxis_transform())
    fig.text(0.5, 0.005, "dashed: toe off  dotted: other leg's heel strike  band: ± sd",
             ha="center", fontsize=7)
    fig.tight_layout(rect=(0, 0.03, 1, 1))
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    return buf.getvalue()
