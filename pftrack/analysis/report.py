"""The gait outputs of one analysis: ``gait.json``, ``gait.csv``, ``cycles.png`` and ``report.html``.

Formats in ``docs/formats.md``; every file is written atomically.
"""

from __future__ import annotations

import base64
import csv
import html
import io
import json
from pathlib import Path

from ..fileio import write_bytes_atomic, write_text_atomic
from .figures import cycles_figure_png

GAIT_FILES = ("gait.json", "gait.csv", "cycles.png", "report.html")
CSV_COLUMNS = ("side", "start_frame", "end_frame", "stride_time_s", "step_time_s", "stance_pct", "swing_pct",
               "double_support_pct", "step_length_leg", "knee_flexion_range_deg", "hip_flexion_range_deg")
_SUMMARY_ROWS = (("cycles", "cycles", ""), ("stride_time_s", "stride time", "s"), ("step_time_s", "step time", "s"),
                 ("stance_pct", "stance", "% of cycle"), ("swing_pct", "swing", "% of cycle"),
                 ("double_support_pct", "double support", "% of cycle"),
                 ("step_length_leg", "step length", "leg lengths"), ("step_length_m", "step length", "m"),
                 ("knee_flexion_range_deg", "knee flexion range", "deg"),
                 ("hip_flexion_range_deg", "hip flexion range", "deg"))


def gait_csv_text(doc: dict) -> str:
    """``gait.csv``: one row per gait cycle; unknown values are empty cells."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_COLUMNS)
    for c in doc["cycles"]:
        w.writerow(["" if c[k] is None else c[k] for k in CSV_COLUMNS])
    return buf.getvalue()


def _fmt(v) -> str:
    if v is None:
        return "n/a"
    return f"{v:.3g}" if isinstance(v, float) else str(v)


def report_html(doc: dict, png: bytes) -> str:
    """A self-contained HTML page: the parameters in tables and the cycle figure embedded (base64)."""
    e = html.escape
    rows = []
    for key, label, unit in _SUMMARY_ROWS:
        if key not in doc["summary"]["left"]:
            continue
        rows.append(f"<tr><td>{e(label)}</td><td>{e(unit)}</td>"
                    + "".join(f"<td>{_fmt(doc['summary'][s][key])}</td>" for s in ("left", "right"))
                    + f"<td>{_fmt(doc['symmetry_index_pct'][key]) if key in doc['symmetry_index_pct'] else ''}</td></tr>")
    overall = [("cadence", doc["cadence_steps_per_min"], "steps/min"),
               ("walking speed", doc["walking_speed_leg_per_s"], "leg lengths/s"),
               ("walking speed", doc["walking_speed_m_per_s"], "m/s"),
               ("frames", doc["frames"], ""), ("frame rate", doc["fps"], "fps"),
               ("frames outside usable runs", doc["frames_excluded"], "")]
    over = "".join(f"<tr><td>{e(a)}</td><td>{_fmt(v)}</td><td>{e(u)}</td></tr>" for a, v, u in overall
                   if not (u == "m/s" and v is None))
    img = base64.b64encode(png).decode("ascii")
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>Gait report: {e(doc['source'])}</title>
<style>body{{font-family:sans-serif;max-width:60em;margin:1em auto}}table{{border-collapse:collapse;margin:1em 0}}
td,th{{border:1px solid #bbb;padding:2px 8px;text-align:right}}td:first-child{{text-align:left}}</style></head>
<body><h1>Gait report</h1>
<p>Poses: <code>{e(doc['source'])}</code>. {e(doc['labels_note'][:1].upper() + doc['labels_note'][1:])}.</p>
<table>{over}</table>
<table><tr><th>parameter</th><th>unit</th><th>left</th><th>right</th><th>symmetry index %</th></tr>
{''.join(rows)}</table>
<img alt="knee and hip flexion over the gait cycle" src="data:image/png;base64,{img}">
<p>{len(doc['events'])} events, {len(doc['cycles'])} cycles (one row each in <code>gait.csv</code>);
events by the coordinate method of Zeni et al. (2008) on Kalman/RTS-smoothed ankle trajectories.
Step length and speed are in leg lengths (hip to ankle){' and metres from the given stature' if doc['stature_m'] else ''}.</p>
</body></html>
"""


def write_gait_outputs(doc: dict, out_dir: str | Path) -> list[str]:
    """Write the four gait files of a ``gait.json`` document into ``out_dir``; returns their names."""
    out = Path(out_dir)
    png = cycles_figure_png(doc)
    write_text_atomic(out / "gait.json", json.dumps(doc, indent=1) + "\n")
    write_text_atomic(out / "gait.csv", gait_csv_text(doc))
    write_bytes_atomic(out / "cycles.png", png)
    write_text_atomic(out / "report.html", report_html(doc, png))
    return list(GAIT_FILES)
