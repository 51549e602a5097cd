#!/usr/bin/env bash
# Issue 26 item 4 (docs/convergence.md, "Model 6"): the paired time-step study, 2 and
# 1 ps, under model 6 (implicit friction) and model 5's law (explicit), on the same relaxed
# model-6 turfs of campaigns/convergence/model6_turfs.toml, two turfs at a time as their
# relaxations finish (it may run beside `campaign run`). Rerunning it continues: a sweep
# reuses the states already in its --out-dir. Tables:
#   python3 docs/scripts/convergence_table.py --turfsim $B --paired --x 2,1 \
#     --group dt=2ps ~/camp/m6/dt_implicit/*.input.h5 \
#     --group dt=1ps ~/camp/m6/dt_implicit/*.time_step_us-1e-6.h5
# Usage: B=path/to/turfsim bash docs/scripts/m6_dt_sweeps.sh   (ledger under ~/camp/m6)
set -u
B=${B:-turfsim}
done_list=~/camp/m6/swept.txt; touch $done_list
while true; do
  ready=()
  for d in ~/camp/m6/jobs/*/; do
    f=$(ls $d/1-relax-0000100000.ckpt 2>/dev/null) || continue
    grep -qxF "$f" $done_list && continue
    ready+=("$f")
  done
  if [ ${#ready[@]} -lt 2 ]; then
    n=$(wc -l < $done_list)
    [ "$n" -ge 12 ] && exit 0
    sleep 30; continue
  fi
  pair=("${ready[0]}" "${ready[1]}")
  $B scene sweep "${pair[@]}" --set time_step_us=2e-6,1e-6 --out-dir ~/camp/m6/dt_implicit --jobs 2 >> ~/camp/m6/sweep_implicit.log 2>&1
  $B scene sweep "${pair[@]}" --set time_step_us=2e-6,1e-6 --with friction_scheme=explicit --out-dir ~/camp/m6/dt_explicit --jobs 2 >> ~/camp/m6/sweep_explicit.log 2>&1
  printf '%s\n' "${pair[@]}" >> $done_list
done
