#!/usr/bin/env bash
# Issue 31's size studies on a Slurm cluster, run from a login node as is:
#
#   TURFSIM=/path/to/turfsim bash campaigns/size/submit.sh [STUDY ...]
#
# STUDY is relax_height, relax_height_tall, width or height (campaigns/size/<STUDY>.toml);
# without one, all four. Every study goes into one ledger, so the height study's first
# three realizations take their relaxations from relax_height*.toml's (the same turfs, the
# same relaxation: stages are shared by content) when those are done first. In phases:
#   1. relax_height, relax_height_tall and width are submitted together;
#   2. height, once phase 1 is finished (so it reuses the relaxations).
# Each phase: plan, submit the unfinished jobs as job arrays (each study's [slurm] table:
# time limit, CPUs, requeue), wait for Slurm to end every task, collect, and submit again
# while a study has unfinished jobs (a task that reaches its time limit checkpoints and
# stops; the next array resumes it from there). At the end each study's report is written
# to $OUT/<campaign name>/ (report.md, report.html, CSV and SVG).
#
# Rerun the same command after any interruption (of this script, of the login node, of
# Slurm): planning again changes nothing, and submit takes up what is unfinished.
#
# Environment:
#   TURFSIM      the turfsim binary (default: turfsim on PATH); on a cluster, a release
#                build (`cargo build --release --locked`) on a path the compute nodes see
#   DB           the ledger (default $HOME/turfsim-size/ledger.sqlite); its folder holds
#                the jobs' checkpoints and the Slurm submissions, on a shared file system
#   OUT          where the reports go (default: the ledger's folder/results)
#   SUBMIT_OPTS  more `campaign submit` options, e.g. "--partition long --account proj"
#   MAX_ROUNDS   submissions per phase before giving up (default 20)
#   POLL_SECS    seconds between looks at Slurm while an array runs (default 60)
#   DRY_RUN=1    plan, print what each study would submit (`submit --dry-run`) and stop
#   STUDY_DIR    where the study files are (default: this script's folder; a test points
#                it at small copies)
set -euo pipefail
here=$(cd "${STUDY_DIR:-$(dirname "$0")}" && pwd)
turfsim=${TURFSIM:-turfsim}
db=${DB:-$HOME/turfsim-size/ledger.sqlite}
out=${OUT:-$(dirname "$db")/results}
max_rounds=${MAX_ROUNDS:-20}
poll=${POLL_SECS:-60}
read -r -a extra <<<"${SUBMIT_OPTS:-}"
command -v "$turfsim" >/dev/null || { echo "submit.sh: no turfsim binary '$turfsim' (set TURFSIM)" >&2; exit 1; }
mkdir -p "$(dirname "$db")"

studies=("$@")
[ ${#studies[@]} -gt 0 ] || studies=(relax_height relax_height_tall width height)
for s in "${studies[@]}"; do
  [ -f "$here/$s.toml" ] || { echo "submit.sh: no study '$s' (no $here/$s.toml)" >&2; exit 1; }
done
say() { echo "[submit.sh $(date -u +%H:%M:%S)] $*"; }

# Plan every study first: a refused file stops the script before anything is submitted.
for s in "${studies[@]}"; do
  say "plan $s"
  "$turfsim" campaign plan "$here/$s.toml" --db "$db" >/dev/null
done

if [ "${DRY_RUN:-0}" = 1 ]; then
  for s in "${studies[@]}"; do
    "$turfsim" campaign submit "$here/$s.toml" --db "$db" --slurm --dry-run ${extra[@]+"${extra[@]}"}
  done
  exit 0
fi

# One phase: submit each study until none has anything left to submit.
phase() {
  local open=("$@") round=0 left s msg
  while [ ${#open[@]} -gt 0 ]; do
    round=$((round + 1))
    [ "$round" -le "$max_rounds" ] || { echo "submit.sh: still unfinished after $max_rounds submissions: ${open[*]}" >&2; exit 1; }
    left=()
    for s in "${open[@]}"; do
      msg=$("$turfsim" campaign submit "$here/$s.toml" --db "$db" --slurm ${extra[@]+"${extra[@]}"})
      echo "$msg"
      # "nothing to submit": every job of the study is done or failed (failed jobs are
      # not retried here: see their errors with `campaign status`, then rerun with
      # SUBMIT_OPTS=--retry-failed).
      case "$msg" in
        "nothing to submit"*) say "$s: finished" ;;
        *) left+=("$s") ;;
      esac
    done
    open=("${left[@]+"${left[@]}"}")
    if [ ${#open[@]} -gt 0 ]; then
      say "round $round: waiting for the arrays of ${open[*]}"
      "$turfsim" campaign collect --db "$db" --wait --poll-secs "$poll"
    fi
  done
}

phase1=() phase2=()
for s in "${studies[@]}"; do
  if [ "$s" = height ]; then phase2+=("$s"); else phase1+=("$s"); fi
done
[ ${#phase1[@]} -eq 0 ] || phase "${phase1[@]}"
[ ${#phase2[@]} -eq 0 ] || phase "${phase2[@]}"

"$turfsim" campaign status --db "$db"
for s in "${studies[@]}"; do
  name=$(sed -n 's/^name = "\(.*\)"$/\1/p' "$here/$s.toml" | head -1)
  say "report $s -> $out/$name"
  "$turfsim" campaign report "$here/$s.toml" --db "$db" --out "$out/$name"
done
