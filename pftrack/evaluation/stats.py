"""Paired comparisons of conditions over the validation sequences.

For two conditions A and B measured on the same n sequences, with the paired
differences d_i = A_i - B_i (lower error is better, so d < 0 favours A):

- ``mean_diff``: mean of d; ``ci95``: percentile bootstrap 95 % interval of
  the mean of d (resampling sequences with replacement, a seeded
  ``numpy.random.Generator``, 10 000 resamples);
- ``wilcoxon``: the two-sided Wilcoxon signed-rank test of ``scipy.stats.wilcoxon``
  (``zero_method="wilcox"``: zero differences dropped, so its n can be smaller
  than the number of sequences; exact null distribution for small n when there
  are no ties, SciPy's default); reported with its statistic, p and n;
- ``rank_biserial``: the matched-pairs rank-biserial correlation
  r = (R+ - R-) / (R+ + R-) on the ranks of |d| (zeros dropped), in [-1, 1];
  +1 when every difference is positive (B better on every sequence);
- ``wins``: sequences where A is lower, where B is lower, ties.

Every p-value is reported with the test's name and the n it rests on. With a
family of comparisons the Holm-adjusted p-values are added (``p_holm``).
"""

from __future__ import annotations

import numpy as np
from scipy import stats as sps

TEST_NAME = "Wilcoxon signed-rank, two-sided"
N_BOOT = 10_000


def bootstrap_ci(d, rng: np.random.Generator, n_boot: int = N_BOOT, level: float = 0.95) -> tuple[float, float]:
    """Percentile bootstrap interval of the mean of ``d``."""
    d = np.asarray(d, float)
    if len(d) == 0:
        return (float("nan"), float("nan"))
    idx = rng.integers(0, len(d), size=(n_boot, len(d)))
    means = d[idx].mean(axis=1)
    a = (1 - level) / 2
    return (float(np.quantile(means, a)), float(np.quantile(means, 1 - a)))


def rank_biserial(d) -> float:
    """Matched-pairs rank-biserial correlation of the differences (zeros dropped)."""
    d = np.asarray(d, float)
    d = d[d != 0]
    if len(d) == 0:
        return float("nan")
    r = sps.rankdata(np.abs(d))
    rp, rm = r[d > 0].sum(), r[d < 0].sum()
    return float((rp - rm) / (rp + rm))


def cohens_dz(d) -> float:
    """Mean of the differences over their standard deviation (ddof=1)."""
    d = np.asarray(d, float)
    if len(d) < 2:
        return float("nan")
    sd = d.std(ddof=1)
    return float(d.mean() / sd) if sd > 0 else float("nan")


def wins(a, b) -> dict:
    """Number of pairs where a is lower, b is lower, and ties."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return {"a": int((a < b).sum()), "b": int((b < a).sum()), "ties": int((a == b).sum())}


def wilcoxon(d) -> dict:
    """The signed-rank test of d against 0, as a dict with its name and n."""
    d = np.asarray(d, float)
    n_nonzero = int((d != 0).sum())
    out = {"test": TEST_NAME, "n": n_nonzero, "statistic": float("nan"), "p": float("nan")}
    if n_nonzero == 0:
        out["note"] = "every difference is zero"
        return out
    r = sps.wilcoxon(d, zero_method="wilcox", alternative="two-sided")
    out["statistic"], out["p"] = float(r.statistic), float(r.pvalue)
    return out


def paired_comparison(a, b, rng: np.random.Generator, label_a: str = "A", label_b: str = "B",
                      metric: str = "") -> dict:
    """All statistics of A vs B over paired samples (d = A - B)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    if a.shape != b.shape or a.ndim != 1:
        raise ValueError("paired samples need two 1-D arrays of the same length")
    ok = np.isfinite(a) & np.isfinite(b)
    a, b = a[ok], b[ok]
    d = a - b
    lo, hi = bootstrap_ci(d, rng)
    return {"a": label_a, "b": label_b, "metric": metric, "n": int(len(d)),
            "mean_a": float(a.mean()) if len(a) else float("nan"),
            "mean_b": float(b.mean()) if len(b) else float("nan"),
            "mean_diff": float(d.mean()) if len(d) else float("nan"),
            "median_diff": float(np.median(d)) if len(d) else float("nan"),
            "ci95": [lo, hi], "ci_method": f"percentile bootstrap, {N_BOOT} resamples",
            "wilcoxon": wilcoxon(d),
            "rank_biserial": rank_biserial(d), "cohens_dz": cohens_dz(d),
            "wins": wins(a, b), "differences": [float(x) for x in d]}


def holm(pvalues) -> list[float]:
    """Holm step-down adjusted p-values (NaN kept as NaN)."""
    p = np.asarray(pvalues, float)
    out = np.full(len(p), np.nan)
    ok = np.flatnonzero(np.isfinite(p))
    order = ok[np.argsort(p[ok])]
    m, running = len(order), 0.0
    for k, i in enumerate(order):
        running = max(running, min(1.0, (m - k) * p[i]))
        out[i] = running
    return [float(x) for x in out]


def comparison_plan() -> list[tuple[str, str, str]]:
    """(family, condition A, condition B): apf vs optimizer in each of the four settings,
    LD vs GD (DM, each method), DM vs CM (LD, each method)."""
    from .protocol import condition_name as c

    plan = [("apf vs optimizer", c(d, m, "apf"), c(d, m, "optimizer"))
            for d in ("LD", "GD") for m in ("DM", "CM")]
    plan += [("LD vs GD", c("LD", "DM", meth), c("GD", "DM", meth)) for meth in ("apf", "optimizer")]
    plan += [("DM vs CM", c("LD", "DM", meth), c("LD", "CM", meth)) for meth in ("apf", "optimizer")]
    return plan


METRICS = (("jae_deg", "joint angle error (deg)"),
           ("jae_relabelled_deg", "joint angle error, best left/right labelling (deg)"),
           ("frames_exchanged", "fraction of frames with left and right exchanged"),
           ("vae_deg", "virtual angle error (deg)"),
           ("frames_until_failure", "frames until failure"), ("s_per_frame", "seconds per frame"))


def all_comparisons(results: dict, seed: int = 0, metrics=None) -> list[dict]:
    """Every planned comparison for every metric, from the per-sequence numbers of ``results``.

    Holm adjustment is applied per metric over the 8 comparisons of the plan.

    Parameters
    ----------
    results : dict
        The content of ``results.json``.
    seed : int
        Seed of the bootstrap's Generator.
    metrics : names from ``METRICS`` (default: all of them, in that order)
    """
    from .protocol import per_sequence

    rng = np.random.default_rng(seed)
    out = []
    for metric, label in METRICS:
        if metrics is not None and metric not in metrics:
            continue
        rows = []
        present = {c["name"] for c in results["conditions"]}
        for family, a, b in comparison_plan():
            if a not in present or b not in present:     # a run of some conditions only
                continue
            r = paired_comparison(per_sequence(results, a, metric), per_sequence(results, b, metric),
                                  rng, a, b, metric)
            r["family"], r["metric_label"] = family, label
            rows.append(r)
        for r, ph in zip(rows, holm([r["wilcoxon"]["p"] for r in rows])):
            r["wilcoxon"]["p_holm"] = ph
        out.extend(rows)
    return out


def format_table(comparisons: list[dict], metrics=("jae_deg",), markdown: bool = False) -> str:
    """The statistics as a text (or Markdown) table."""
    head = ["metric", "A", "B", "n", "mean A", "mean B", "mean A-B", "95% CI (bootstrap)",
            "Wilcoxon W", "p", "p (Holm)", "rank-biserial r", "wins A/B/tie"]
    lines = []
    for r in comparisons:
        if r["metric"] not in metrics:
            continue
        w = r["wilcoxon"]
        lines.append([r["metric"], r["a"], r["b"], str(r["n"]), _f(r["mean_a"]), _f(r["mean_b"]),
                      _f(r["mean_diff"], signed=True), f"[{_f(r['ci95'][0], signed=True)}, {_f(r['ci95'][1], signed=True)}]",
                      _f(w["statistic"], 1), _p(w["p"]) + f" (n={w['n']})", _p(w.get("p_holm")),
                      _f(r["rank_biserial"], signed=True),
                      f"{r['wins']['a']}/{r['wins']['b']}/{r['wins']['ties']}"])
    note = (f"Test: {TEST_NAME} (scipy.stats.wilcoxon, zeros dropped; n = non-zero pairs); "
            "CI: percentile bootstrap of the mean difference; effect size: matched-pairs "
            "rank-biserial correlation (negative = A lower). Holm over the 8 comparisons of each metric.")
    if markdown:
        t = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        t += ["| " + " | ".join(x.replace("|", "/") for x in row) + " |" for row in lines]
        return "\n".join(t) + "\n\n" + note + "\n"
    widths = [max(len(h), *(len(row[i]) for row in lines)) if lines else len(h) for i, h in enumerate(head)]
    fmt = "  ".join("{:<%d}" % w for w in widths)
    return "\n".join([fmt.format(*head)] + [fmt.format(*row) for row in lines] + ["", note])


def _f(x, nd: int = 2, signed: bool = False) -> str:
    if x is None or not np.isfinite(x):
        return "n/a"
    return f"{x:+.{nd}f}" if signed else f"{x:.{nd}f}"


def _p(p) -> str:
    if p is None or not np.isfinite(p):
        return "n/a"
    return f"{p:.3g}" if p >= 1e-4 else f"{p:.1e}"
