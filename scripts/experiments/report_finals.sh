#!/usr/bin/env bash
# A finished final into docs (issue 13): copy its small files to docs/data/final_<world>/ (no
# checkpoints, no TensorBoard or CSV-logger folders) and write its report, with the asked pairs
# of docs/results.md's claims table, from that copy into docs/figures/final_<world>/.
# Run from main's checkout once every job of the final has ended ("finished", or "diverged", which
# the report shows as such) in --status.
#   usage: scripts/experiments/report_finals.sh homing|acrobot [SOURCE] (JOBS=n: a smaller final)
set -euo pipefail
cd "$(dirname "$0")/../.."
world=${1:?"usage: $0 homing|acrobot [SOURCE]: which final to report"}
case $world in
  homing) src=${2:-/work/exp3/outputs/final/khepera_homing}; name=final_khepera_homing; jobs=10
    pairs=(--versus "TD(0.9) [dutch]" "TD(0.8) [dutch]" --versus "TD(0.9) [dutch]" "TD(0.95) [dutch]"
      --versus "TD(0.95) [dutch]" "TD(0.4) [dutch]"
      --versus td_conj_hs_paper_accumulating "TD(0.5)" --versus td_conj_hs_dutch "TD(0.95) [dutch]"
      --versus td_conj_hs_paper_accumulating td_conj_hs_dutch
      --versus td_conj_fr_accumulating "TD(0.5)" --versus td_conj_pr_paper_dutch "TD(0) [dutch]") ;;
  acrobot) src=${2:-/work/exp4/outputs/final/acrobot}; name=final_acrobot; jobs=24
    pairs=(--versus "TD(0.9) [dutch]" "TD(0.8) [dutch]" --versus "TD(0.9) [dutch]" "TD(0.95) [dutch]"
      --versus "TD(0.9)" "TD(0.8)" --versus "TD(0.9)" "TD(0.95)"
      --versus td_conj_hs_accumulating "TD(0.5)" --versus td_conj_hs_dutch "TD(0.5) [dutch]"
      --versus td_conj_hs_paper_accumulating "TD(0.5)"
      --versus td_conj_hs_paper_accumulating td_conj_hs_accumulating
      --versus td_conj_fr_accumulating "TD(0.5)" --versus "TD(0.9)" "TD(0.5)"
      --versus "TD(0.9) [dutch]" "TD(0.5) [dutch]"
      --versus td_conj_fr_paper_accumulating td_conj_fr_accumulating
      --versus td_conj_pr_paper_accumulating td_conj_pr_accumulating) ;;
  *) echo "$0: unknown world '$world': choose homing or acrobot" >&2; exit 2 ;;
esac
jobs=${JOBS:-$jobs}
[ -f "$src/multirun.yaml" ] || { echo "$0: $src holds no multirun.yaml: not a final's sweep folder" >&2; exit 2; }
.venv/bin/homing-report --status "$src"
ended=$(grep -lE '"status": "(finished|diverged)"' "$src"/*/results.json 2>/dev/null | wc -l)
if [ "$ended" -ne "$jobs" ]; then
  echo "$0: $ended of the final's $jobs jobs have ended in $src (above): no report yet" >&2
  exit 1
fi
data=docs/data/$name
rm -rf "$data" && mkdir -p "$data"
tar -C "$src" --exclude=checkpoint.pt --exclude=csv_logs --exclude=tb --exclude=report -cf - . |
  tar -C "$data" -xf -
.venv/bin/python scripts/experiments/theta_extent_from_checkpoints.py "$src" "$data"
.venv/bin/homing-report "$data" --out "docs/figures/$name" "${pairs[@]}"
echo "data: $data ($(du -sh "$data" | cut -f1)); report: docs/figures/$name/final.md"
