"""``results.md``: the tables of an experiment, generated from its ``results.json``."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..fileio import write_text_atomic
from . import stats

FIGURES = (("fig6ab_angles.png", "True vs estimated joint angles over time (Fig. 6A/B counterpart)"),
           ("fig6c_pca.png", "True and estimated motion on the first three principal components (Fig. 6C)"),
           ("fig6d_conditions.png", "Error vs frame, LD/GD x DM/CM (Fig. 6D)"),
           ("box_methods.png", "Per-sequence errors by condition"),
           ("speed_accuracy.png", "Speed vs accuracy at several budgets"))



def _apf_search(ts: dict) -> str:
    """The particle search of a run's settings in words (runs before the partitioned search were flat)."""
    if ts.get("search", "flat") == "partitioned":
        return (f"partitioned search ({' → '.join(ts['stages'])}), {ts['particles']} particles × "
                f"{ts['stage_layers']} layers per stage, {ts['refine_sweeps']} compass sweeps")
    return f"{ts['particles']} particles × {ts['layers']} layers"


def _weights(ts: dict) -> str:
    if ts.get("weights") is not None:
        return str(tuple(ts["weights"]))
    from ..track.objective import CARDBOARD_WEIGHTS, DEFAULT_WEIGHTS

    return f"per body model: DM {DEFAULT_WEIGHTS}, CM {CARDBOARD_WEIGHTS}"


def _machine(c: dict) -> str:
    """The CPU and libraries in words; empty for results.json written before they were recorded."""
    m, v = c["machine"], c.get("versions") or {}
    parts = [f"{m['cpu_model']}" if m.get("cpu_model") else "",
             f"kernels compiled for {m['jit_target']}" if m.get("jit_target") else "",
             ", ".join(f"{k} {v[k]}" for k in ("numpy", "scipy", "numba") if k in v)]
    parts = [p for p in parts if p]
    return f"; {'; '.join(parts)}" if parts else ""


def _f(x, nd=2):
    return "n/a" if x is None or not np.isfinite(x) else f"{x:.{nd}f}"


def _pct(x) -> str:
    return "n/a" if x is None or not np.isfinite(x) else f"{100 * x:.0f} %"


def _statuses(counts: dict) -> str:
    return ", ".join(f"{k} {v}" for k, v in counts.items()) or "—"


def condition_table(results: dict) -> str:
    """The per-condition table of results.md (from ``results["summary"]``)."""
    rows = ["| condition | n | joint angle error, mean ± sd (median) | best left/right labelling, mean ± sd "
            "(median) | frames exchanged (sequences > 10 %) | virtual angle error | "
            "frames until failure (mean / frames) | tracked whole sequence | s per frame | "
            "within ±1σ / ±2σ (apf) | frames per status |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for name, d in results["summary"].items():
        cal = (f"{_f(100 * d['within_1sigma'], 0)} % / {_f(100 * d['within_2sigma'], 0)} %"
               if "within_1sigma" in d else "—")
        rows.append(f"| {name} | {d['n']} | {_f(d['jae_deg_mean'])} ± {_f(d['jae_deg_sd'])} "
                    f"({_f(d['jae_deg_median'])}) | {_f(d['jae_relabelled_deg_mean'])} ± "
                    f"{_f(d['jae_relabelled_deg_sd'])} ({_f(d['jae_relabelled_deg_median'])}) | "
                    f"{_pct(d['frames_exchanged_mean'])} ({d['sequences_exchanged']} of {d['n']}) | "
                    f"{_f(d['vae_deg_mean'])} | "
                    f"{_f(d['frames_until_failure_mean'], 1)} / {_f(d['frames_mean'], 1)} | "
                    f"{d['tracked_whole_sequence']} of {d['n']} | {_f(d['s_per_frame_mean'], 3)} | {cal} | "
                    f"{_statuses(d['status_counts'])} |")
    return "\n".join(rows) + "\n"


def sequence_table(results: dict) -> str:
    """The per-sequence table of results.md: the three left/right figures and frames until failure."""
    names = [c["name"] for c in results["conditions"]]
    rows = ["| sequence | subject | frames | database rows | " + " | ".join(names) + " |",
            "|---|---|---|---|" + "---|" * len(names)]
    for s in results["sequences"]:
        cells = []
        for n in names:
            r = s["results"][n]
            cells.append(f"{_f(r['jae_deg'])} / {_f(r['jae_relabelled_deg'])} / {_pct(r['frames_exchanged'])} "
                         f"({r['frames_until_failure']})")
        rows.append(f"| {s['name']} | {s.get('subject', 'n/a')} | {s['frames']} | {s.get('db_rows', 'n/a')} | "
                    + " | ".join(cells) + " |")
    return ("\n".join(rows) + "\n\nCells: joint angle error as labelled / with the better left/right labelling "
            "of the whole track, in degrees / frames exchanged (frames until failure).\n")


def speed_table(results: dict) -> str:
    pts = results.get("speed_accuracy") or []
    if not pts:
        return "(no speed–accuracy sweep in this run)\n"
    rows = ["| method | budget | n sequences | joint angle error (deg) | s per frame |", "|---|---|---|---|---|"]
    for p in pts:
        rows.append(f"| {p['method']} | {p['label']} | {p['n']} | {_f(p['jae_deg'])} | {_f(p['s_per_frame'], 3)} |")
    return "\n".join(rows) + "\n"


def _tracked_shapes(c: dict) -> str:
    if c.get("validation_shapes", "database") == "database":   # results.json before the option
        return f"{len(c['shapes'])} shapes (the database's)"
    return (f"the {len(c['tracked_shapes'])} bodies outside the database ({', '.join(c['tracked_shapes'])}; "
            f"the database holds {len(c['shapes'])} others)")


def render_markdown(results: dict) -> str:
    c = results["config"]
    ts = c["tracker_settings"]
    from .metrics import EXCHANGE_MARGIN_DEG
    from .protocol import mocap_folders

    holdout = c.get("holdout", "trial")   # results.json before the option held out the trial
    subjects = sorted({str(s) for s in (c.get("trial_subjects") or {}).values()})
    of_subjects = f" of subjects {', '.join(subjects)}" if subjects else ""
    folders = ", ".join(f"`{m}`" for m in mocap_folders(c["mocap"]))
    held = ("without every trial of its subject, leave-subject-out," if holdout == "subject"
            else "without its trial (other trials of the same subject stay in it)")
    lines = [f"# Experiment results ({c['fps']:g} fps{', --quick' if c.get('quick') else ''})", "",
             f"Generated from `results.json` ({results['created']}), total {_f(results.get('seconds_total') or float('nan'), 0)} s.",
             "",
             f"- {len(results['sequences'])} validation sequences (seeded choice, seed {c['seed']}) from "
             f"{len(c['trials'])} trials{of_subjects} × {_tracked_shapes(c)} in {folders}; trials never "
             f"validated (used for tuning): {', '.join(c['excluded_tuning_trials']) or 'none'}.",
             f"- Each sequence tracked against the database {held} ({c['db_rows']} rows, "
             f"{c['db_sequences']} sequences before removal), from its true first two frames; "
             f"frames capped at {c['frames'] or 'the whole trial'}.",
             f"- apf {_apf_search(ts)}; optimizer (Powell) at most "
             f"{ts['max_evals']} evaluations per frame; weights (a, b, c) {_weights(ts)}; {c['jobs']} worker process(es) "
             f"on {c['machine']['cpus']} CPUs (times are wall time per frame under that load){_machine(c)}.",
             "- Errors exclude the two given frames. Failure: the joint angle error stays above 15° for 5 frames.",
             "- Left/right labels (DESIGN.md): a side-view silhouette is the same with the subject's left and right "
             "limbs exchanged, so each track is scored as labelled, with the better of its two whole-track "
             f"labellings, and by its frames exchanged (frames where the exchanged truth is more than "
             f"{EXCHANGE_MARGIN_DEG:g}° closer).",
             "", "## Per condition", "", condition_table(results),
             "## Statistics (paired over sequences, d = A − B, lower is better)", "",
             stats.format_table(results["statistics"], metrics=("jae_deg", "jae_relabelled_deg"), markdown=True),
             "### Other metrics", "",
             stats.format_table(results["statistics"],
                                metrics=("frames_exchanged", "vae_deg", "frames_until_failure", "s_per_frame"),
                                markdown=True),
             "## Speed vs accuracy (LD+DM)", "", speed_table(results),
             "## Per sequence", "", sequence_table(results), "## Figures", ""]
    for fn, title in FIGURES:
        lines.append(f"![{title}]({fn})")
        lines.append("")
    return "\n".join(lines)


def write_report(results: dict, out_dir: str | Path) -> Path:
    path = Path(out_dir) / "results.md"
    write_text_atomic(path, render_markdown(results))
    return path
