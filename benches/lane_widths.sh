#!/usr/bin/env bash
# The lane widths side by side, as whole processes (docs/PERFORMANCE.md, "The lane width"):
# `simulate` and `grad` of 2048 designs (examples/designs64.json 32 times), Earth, 60 N/kg, the
# full horizon, one thread, under both models, each width in turn PAIRS times; prints each
# width's median CPU seconds (user + sys, /usr/bin/time) and the median of the paired ratios
# against the widest. A shared machine's noise moves single runs; the paired ratio is the claim.
#
#   bash benches/lane_widths.sh [BINARY] [PAIRS]    (default target/release/spheropod, 5)
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${1:-target/release/spheropod}
PAIRS=${2:-5}
designs=$(mktemp --suffix=.json)
trap 'rm -f "$designs"' EXIT
python3 -c "import json,sys; d=json.load(open('examples/designs64.json')); json.dump(d*32, open(sys.argv[1],'w'))" "$designs"
widths=$(python3 - "$BIN" <<'PY'
import subprocess, sys
ok = [w for w in (8, 4, 2, 1) if subprocess.run([sys.argv[1], "simulate", "--design", "examples/centre.json", "--gravity", "mars",
      "--force-cap", "60", "--steps", "1", "--lanes", str(w)], capture_output=True).returncode == 0]
print(" ".join(map(str, ok)))
PY
)
echo "CPU: $(lscpu | sed -n 's/^Model name: *//p'), lane widths it runs: $widths"
for model in spec rigid; do
  for cmd in simulate grad; do
    for i in $(seq "$PAIRS"); do
      for w in $widths; do
        t=$( { /usr/bin/time -f "%U %S" env RAYON_NUM_THREADS=1 "$BIN" "$cmd" --design "$designs" --gravity earth \
               --force-cap 60 --model "$model" --lanes "$w" >/dev/null; } 2>&1 | tail -1 | awk '{print $1 + $2}')
        echo "$w $t"
      done
    done | python3 -c "
import statistics as st, sys
runs = {}
for line in sys.stdin:
    w, t = line.split()
    runs.setdefault(int(w), []).append(float(t))
widest = max(runs)
parts = []
for w in sorted(runs, reverse=True):
    ratio = st.median(a / b for a, b in zip(runs[w], runs[widest]))
    parts.append(f'{w} lane{"s" if w > 1 else ""} {st.median(runs[w]):.2f} s ({ratio:.2f}x)')
print('$model $cmd: ' + ', '.join(parts))
"
  done
done
