"""Wall time of each finished job of a campaign from its ledger (job_stages started_at and
finished_at, all stages), grouped by [[variant]] label, seed density and cone angle: mean, min and max
seconds per job, and the relaxation's mean steps per second. The report leaves wall times
out (it must be byte-identical from run to run); this is where docs/turf.md takes them.

    python3 docs/scripts/wall_times.py LEDGER CAMPAIGN
"""
import json
import sqlite3
import sys

ledger, campaign = sys.argv[1:3]
db = sqlite3.connect(f"file:{ledger}?mode=ro", uri=True)
cols = [r[1] for r in db.execute("PRAGMA table_info(campaign_jobs)")]
label = "c.variant" if "variant" in cols else "''"
rows = db.execute(
    f"""SELECT {label}, j.params_json,
               (SELECT MAX(s.finished_at) - MIN(s.started_at) FROM job_stages s WHERE s.job_id = j.id),
               (SELECT s.rate FROM job_stages s WHERE s.job_id = j.id AND s.stage = 'relax')
          FROM jobs j JOIN campaign_jobs c ON c.job_id = j.id
         WHERE c.campaign = ? AND c.active = 1 AND j.state = 'done' ORDER BY j.seq""",
    (campaign,),
).fetchall()
groups = {}
for variant, params, wall, rate in rows:
    p = json.loads(params)
    # Schema 5 keeps the label per campaign; schema 4 kept it in the job's parameters.
    v = variant if "variant" in cols else p.get("variant", "")
    key = (v, p["seed_density_per_um2"], p["cone_angle_deg"])
    groups.setdefault(key, []).append((wall, rate or float("nan")))
print("| variant | rho_S (1/um^2) | alpha (deg) | jobs | wall s per job: mean [min, max] | relax steps/s |")
print("|---|---|---|---|---|---|")
for (v, rho, a), xs in groups.items():
    w = [x[0] for x in xs]
    r = [x[1] for x in xs]
    print(f"| {v or '-'} | {rho:g} | {a:g} | {len(xs)} | {sum(w) / len(w):.0f} [{min(w):.0f}, {max(w):.0f}] "
          f"| {sum(r) / len(r):.0f} |")
