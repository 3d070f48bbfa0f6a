#!/bin/sh
# Bitwise check of a refactoring: `af-hemo validate --json` and a fixed-seed `af-hemo study`
# from this tree against a baseline directory made the same way (first run: --baseline).
#   scripts/check_bitwise.sh OUT_DIR [BASELINE_DIR]
# With one argument it only produces OUT_DIR/validate.json and OUT_DIR/study/results.json.
set -e
out=$1
base=$2
here=$(cd "$(dirname "$0")/.." && pwd)
py=${PYTHON:-$here/.venv/bin/python}
mkdir -p "$out"
nice "$py" -m af_hemo_ros.cli validate --json "$out/validate.json" > "$out/validate.out"
nice "$py" -m af_hemo_ros.cli study --beats 300 --seed 1 --jobs 2 --quiet --out "$out/study" > "$out/study.out"
if [ -n "$base" ]; then
    "$py" "$here/scripts/compare_results.py" "$base/validate.json" "$out/validate.json"
    "$py" "$here/scripts/compare_results.py" "$base/study/results.json" "$out/study/results.json"
fi
