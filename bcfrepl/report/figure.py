"""The report's opening figure: each claim's value over the paper's, per quantity, on a log scale."""

from __future__ import annotations

from .table import HELD_OUT_SETS, claim_set, models_of, quantity_groups

# --- the opening figure --------------------------------------------------------------------------
SET_MARKERS = {"validation": "o", "test": "s", "fitted": "x"}  #: how the figure marks a claim's set


def replication_figure(table, default: str | None = None, floor: float = 0.05) -> bytes | None:
    """The report's opening figure (PNG bytes): per quantity (the default's grouping, the fitted
    claims apart), ours over the paper's on a log scale with the +-20 % band shaded, one dot per
    claim and model, the set marked by the marker (:data:`SET_MARKERS`), the default in colour beside
    the other models in grey. A ratio at or below ``floor`` (a sign change, a gait that barely
    swims) is drawn on the floor with a downward triangle. None without models or held-out claims."""
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    ms = models_of(table)
    if not ms:
        return None
    default = default if default in ms else ms[0]
    order = [default, *(m for m in ms if m != default)]
    q_default = quantity_groups(table, default)
    sets_default = claim_set(table, default)
    keep = sets_default.isin([*HELD_OUT_SETS, "held out", "fitted"])
    if not keep.any():
        return None
    groups = [
        (q if s in (*HELD_OUT_SETS, "held out") and q else f"fitted ({default})")
        for q, s in zip(q_default[keep], sets_default[keep])
    ]
    names = list(dict.fromkeys(groups))
    x_of = {n: i for i, n in enumerate(names)}
    sub = table[keep]
    fig, ax = plt.subplots(figsize=(max(7.0, 0.9 * len(names) + 2.5) + 3.0, 4.6))
    ax.axhspan(0.8, 1.2, color="#2e7d32", alpha=0.15, lw=0, label="within 20 %")
    ax.axhline(1.0, color="#2e7d32", lw=0.8)
    width = 0.7
    for k, m in enumerate(order):
        off = (k - (len(order) - 1) / 2) * width / max(len(order), 1)
        sets_m = claim_set(table, m)[keep]
        ratio = (sub[m].astype(float) / sub["paper"].astype(float)).to_numpy()
        for s, mk in SET_MARKERS.items():
            for xg, r, sm in zip(groups, ratio, sets_m):
                if sm != s and not (s == "validation" and sm == "held out"):
                    continue
                low = not np.isfinite(r) or r <= floor
                ax.scatter(
                    x_of[xg] + off,
                    floor if low else r,
                    marker="v" if low else mk,
                    s=28 if m == default else 16,
                    color="C3" if m == default else "0.55",
                    alpha=0.9 if m == default else 0.6,
                    linewidths=1.2,
                    zorder=3 if m == default else 2,
                )
    for s, mk in SET_MARKERS.items():
        ax.scatter([], [], marker=mk, color="0.3", label=s)
    ax.scatter([], [], marker="o", color="C3", label=f"default: {default}")
    ax.scatter([], [], marker="o", color="0.55", label="other models, left to right:\n" + "\n".join(order[1:]))
    ax.scatter([], [], marker="v", color="0.3", label=f"ratio <= {floor:g} (or another sign)")
    ax.set_yscale("log")
    all_r = np.abs(sub[order].astype(float).to_numpy().T / sub["paper"].astype(float).to_numpy())
    top = float(np.nanmax(np.where(np.isfinite(all_r), all_r, np.nan))) if np.isfinite(all_r).any() else 1.0
    ax.set_ylim(floor * 0.8, max(10.0, 1.3 * top))
    ax.set_xticks(range(len(names)), [n.replace("; ", "\n") for n in names], rotation=30, ha="right", fontsize=8)
    ax.set_ylabel("ours / paper")
    ax.set_title("Each claim: ours over the paper's, per quantity (the default's grouping)", fontsize=10)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    ax.grid(axis="y", alpha=0.3, which="both")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    return buf.getvalue()
