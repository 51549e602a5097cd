#!/usr/bin/env python3
"""The paper grid's block of docs/results.md, cut from a `campaign report` of
campaigns/paper.toml and the ledger's `campaign status --json` (issue 12 item 4).

    paper_results.py REPORT_DIR STATUS_JSON [--figures DIR] [--into docs/results.md]

Prints Markdown: the state of the run (finished jobs, realizations per point, wall time from
the status), then these sections of REPORT_DIR/report.md, verbatim: the adaptive-ensemble
table, Table 1, the fits of (18) (least squares and bootstrap), the ensembles per grid point
(only the rows named in ROWS), the comparison with the paper (Table 2's E and density,
sigma_b / E, (19), the Fig. 10 ordering) and the fits of (19) and of sigma_b against l.
With --figures, the report's ensemble figures are copied there as paper_*.svg and linked.
With --into, the block replaces what stands between the file's `<!-- PAPER-GRID -->` and
`<!-- /PAPER-GRID -->` lines instead of being printed, and the figures are linked relative
to that file's folder. Nothing is computed here that the report or the status does not
print, so the page says what the code says.
"""

import argparse
import contextlib
import io
import json
import os
import re
import shutil

# Rows of "Ensembles per grid point" kept on the page (the report has them all).
ROWS = [
    "E (MPa)",
    "first peak (MPa)",
    "sigma_b (MPa)",
    "sigma_b / E (1)",
    "lambda (turf mean) (um)",
    "K after relaxation (1/um)",
    "l (1/um^2)",
    "gamma (1/um)",
    "binormal alignment, relaxed (1)",
    "binormal alignment, strain_0.1 (1)",
]

FIGURES = [
    ("fig_sigma_b_vs_l_ensemble.svg", "sigma_b against l, ensemble means with 95 % intervals (Fig. 9a)"),
    ("fig_stress_strain_ensemble.svg", "stress-strain, ensemble mean and band per grid point"),
    ("fig_table1_after.svg", "K after relaxation, ours with intervals and the paper's (Table 1)"),
    ("fig_lambda_fit.svg", "lambda sqrt(l) against gamma / K, with the paper's (19)"),
]


def sections(md):
    """Heading -> body (up to the next heading of any level)."""
    out = {}
    parts = re.split(r"^(#+ .*)$", md, flags=re.M)
    for i in range(1, len(parts) - 1, 2):
        out[parts[i].lstrip("#").strip()] = parts[i + 1].strip("\n")
    return out


def keep_rows(body, names):
    """The table of `body` with only its header and the rows whose first cell is in names."""
    lines = body.splitlines()
    out = []
    for ln in lines:
        if not ln.startswith("|"):
            out.append(ln)
            continue
        cells = [c.strip() for c in ln.strip("|").split("|")]
        if cells[0] in ("quantity",) or set(cells[0]) <= set("-") or cells[0] in names:
            out.append(ln)
    return "\n".join(out)


def hms(s):
    s = int(round(s))
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("report_dir")
    ap.add_argument("status_json")
    ap.add_argument("--figures")
    ap.add_argument("--into")
    a = ap.parse_args()
    if a.into:
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf):
            block(a)
        text = open(a.into).read()
        start, end = "<!-- PAPER-GRID -->\n", "<!-- /PAPER-GRID -->"
        i = text.index(start) + len(start)
        j = text.index(end, i)
        open(a.into, "w").write(text[:i] + buf.getvalue() + text[j:])
    else:
        block(a)


def block(a):
    md = open(os.path.join(a.report_dir, "report.md")).read()
    st = json.load(open(a.status_json))
    sec = sections(md)
    head = md.split("\n## ", 1)[0]
    version = re.search(r"code version: (.*)", head).group(1)
    finished = re.search(r"finished jobs: (\d+)", head).group(1)
    jobs = st["jobs"]
    points = st.get("ensembles", [])
    done_pts = sum(1 for p in points if p["done"] >= 4)
    busy = sum(s.get("done_wall_s", 0.0) for s in st["stages"])
    print(f"- code: {version}; finished jobs: {finished} "
          f"(ledger: {jobs.get('done', 0)} done, {jobs.get('running', 0)} running, "
          f"{jobs.get('pending', 0)} pending, {jobs.get('failed', 0)} failed)")
    print(f"- grid points with their first 4 realizations done: {done_pts} of {len(points)}")
    settled = [p for p in points if p["decision"]["status"] != "waiting"]
    print(f"- grid points settled (converged, or at the maximum of realizations): "
          f"{len(settled)} of {len(points)}")
    # Finished: every point settled and no job left to run.
    finished_all = (len(settled) == len(points) and not jobs.get("running", 0)
                    and not jobs.get("pending", 0))
    so_far = "" if finished_all else " so far"
    if st.get("span_s") is not None:
        print(f"- wall time{so_far}: {hms(st['span_s'])} from the first stage start to the last "
              f"stage end (pauses included), {hms(busy)} of worker time in finished stages "
              f"(2 workers of 1 thread)")
    if st.get("active_s") is not None:
        print(f"- active wall time: {hms(st['active_s'])} with a job computing (`campaign status`: "
              f"the checkpoint records without the interruptions, pauses and gaps between runs)")
    print()
    for title, name in [
        ("Adaptive ensembles", "Adaptive ensembles"),
        ("Table 1: mean curvature K (1/um), (before) after relaxation",
         "Table 1: mean curvature K (1/um), (before) after relaxation"),
        ("Fits of eq. (18)", "Fits of eq. (18) (relaxed turfs, w = walk step)"),
        ("Ensembles per grid point (selected rows)", "Ensembles per grid point"),
        ("Against the paper (Table 2, sigma_b / E, (19), Fig. 10)", "Against the paper"),
        ("Fits of (19) and of sigma_b against l (Fig. 9a)", "Fits with intervals"),
    ]:
        body = sec.get(name)
        if body is None:
            continue
        if name == "Adaptive ensembles":
            body = body.split("\nJobs and the content hashes")[0]
        if name == "Ensembles per grid point":
            body = keep_rows(body, ROWS)
        print(f"### {title}\n\n{body.strip()}\n")
    if a.figures:
        os.makedirs(a.figures, exist_ok=True)
        for f, caption in FIGURES:
            src = os.path.join(a.report_dir, f)
            if os.path.exists(src):
                dst = os.path.join(a.figures, "paper_" + f[len("fig_"):])
                shutil.copyfile(src, dst)
                link = os.path.relpath(dst, os.path.dirname(a.into)) if a.into else dst
                print(f"![{caption}]({link})\n")


if __name__ == "__main__":
    main()
