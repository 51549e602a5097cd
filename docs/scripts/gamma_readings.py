"""Which reading of the connectivity gamma does the paper's (18c) imply? For every finished
job of a campaign, the relaxed state's contacts are counted by `turfsim scene stats --json`
(merged contacts and close segment pairs, and the tube length), and gamma is formed four
ways: merged contacts counted on both tubes they join (turfsim's gamma, 2 C / L), once
(C / L), close segment pairs on both tubes (2 P / L) and once (P / L). For each reading:
the mean per seed density with its 95 % Student-t interval over the jobs there, the paper's
(18c) value 0.22 + 0.02 w^2 rho_S (w = 1 um), and the least-squares fit
gamma w = a + b w^2 rho_S with standard errors. Used in docs/turf.md.

    python3 docs/scripts/gamma_readings.py LEDGER CAMPAIGN [--turfsim PATH]
"""
import json
import math
import os
import sqlite3
import subprocess
import sys

args = sys.argv[1:]
turfsim = "turfsim"
if "--turfsim" in args:
    i = args.index("--turfsim")
    turfsim = args[i + 1]
    del args[i:i + 2]
ledger, campaign = args[0], args[1]
root = os.path.dirname(os.path.abspath(ledger))
db = sqlite3.connect(f"file:{ledger}?mode=ro", uri=True)
rows = db.execute(
    """SELECT j.id, j.params_json,
              (SELECT k.path FROM checkpoints k WHERE k.job_id = j.id AND k.stage = 'relax'
                 ORDER BY k.step DESC LIMIT 1)
         FROM jobs j JOIN campaign_jobs c ON c.job_id = j.id
        WHERE c.campaign = ? AND c.active = 1 AND j.state = 'done' ORDER BY j.seq""",
    (campaign,),
).fetchall()

# t(0.975, df) for df = 1..30 (standard tables), 1.96 beyond.
T975 = [12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179,
        2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064,
        2.060, 2.056, 2.052, 2.048, 2.045, 2.042]


def t_interval(v):
    n = len(v)
    m = sum(v) / n
    if n < 2:
        return m, float("nan")
    sd = math.sqrt(sum((x - m) ** 2 for x in v) / (n - 1))
    return m, (T975[n - 2] if n - 1 <= 30 else 1.96) * sd / math.sqrt(n)


def fit(xs, ys):
    n = len(xs)
    mx, my = sum(xs) / n, sum(ys) / n
    sxx = sum((x - mx) ** 2 for x in xs)
    b = sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sxx
    a = my - b * mx
    res = [y - a - b * x for x, y in zip(xs, ys)]
    s2 = sum(r * r for r in res) / (n - 2)
    return a, math.sqrt(s2 * (1 / n + mx * mx / sxx)), b, math.sqrt(s2 / sxx)


readings = {
    "2 contacts / L (turfsim)": lambda s: 2 * s["contacts"] / s["tube_length_um"],
    "contacts / L": lambda s: s["contacts"] / s["tube_length_um"],
    "2 close pairs / L": lambda s: 2 * s["close_pairs"] / s["tube_length_um"],
    "close pairs / L": lambda s: s["close_pairs"] / s["tube_length_um"],
}
data = []  # (rho_S, w, stats)
for job, params, path in rows:
    p = json.loads(params)
    out = subprocess.run([turfsim, "scene", "stats", os.path.join(root, path), "--json"],
                         check=True, capture_output=True, text=True).stdout
    data.append((p["seed_density_per_um2"], p["turf"]["walk_step_um"], json.loads(out)))
rhos = sorted({d[0] for d in data})
print(f"{len(data)} relaxed turfs of campaign {campaign}; gamma in 1/um, "
      "mean +- 95 % t half-width over the jobs at each density")
print()
print("| reading | " + " | ".join(f"rho_S = {r:g} /um^2" for r in rhos)
      + " | fit a (paper 0.22) | fit b (paper 0.02) |")
print("|---|" + "---|" * len(rhos) + "---|---|")
print("| paper (18c) | " + " | ".join(f"{0.22 + 0.02 * r:.3f}" for r in rhos) + " | | |")
for name, g in readings.items():
    cells = []
    for r in rhos:
        m, h = t_interval([g(s) for rho, _, s in data if rho == r])
        cells.append(f"{m:.3f} +- {h:.3f}")
    xs = [w * w * rho for rho, w, _ in data]
    ys = [g(s) * w for rho, w, s in data]
    if len(rhos) >= 2:
        a, sa, b, sb = fit(xs, ys)
        tail = f"{a:.3f} +- {sa:.3f} | {b:.4f} +- {sb:.4f}"
    else:
        tail = "- | -"
    print(f"| {name} | " + " | ".join(cells) + f" | {tail} |")
