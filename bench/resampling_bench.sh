#!/usr/bin/env bash
# Reference resampling against the paper's (docs/method.md, extraction step 2;
# docs/robustness.md, "Reference resampling"): the identify bench's real
# assets (pieces of the shared scans and the two models) are each embedded
# with the default parameters, then four suspects are made in place (the
# marked copy; cut to half by a random plane; half the points removed plus
# noise; a single view), and each is verified both ways. Prints a Markdown
# table: per family and suspect, how many are present at the threshold
# Identify applies among 1000 assets (log10 p <= -9.3: 1e-6 Sidak-corrected
# over 2 x 1000 tests), and the median log10 p each way.
#
#   bench/resampling_bench.sh [BUILD_DIR]      (needs ../shared/data; about 5 min on 2 cores)
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build}
lab=$build/lab/pointmark-lab
for exe in "$lab" "$build/bench/identify_bench"; do
  [ -x "$exe" ] || { echo "resampling_bench.sh: missing $exe (build it first)" >&2; exit 2; }
done
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
mkdir "$work/assets"
"$build/bench/identify_bench" --dump-real "$work/assets" >&2
head -c 32 /dev/zero | tr '\0' 'k' > "$work/key"

one() {  # one asset: "NAME none P R crop50 P R thin50noise P R view P R"
  local f=$1 b w
  b=$(basename "$f" .ply)
  w=$work/$b
  mkdir "$w"
  "$lab" embed --in "$f" --out "$w/m.ply" --key-file "$work/key" --record "$w/r.rec" --threads 1 \
    --quiet >/dev/null 2>&1 || { echo "$b embed-failed"; return; }
  "$lab" attack crop_plane --in "$w/m.ply" --out "$w/crop50.ply" -p percent=50 -p direction=random \
    --seed 2 >/dev/null 2>&1
  "$lab" attack remove --in "$w/m.ply" --out "$w/t.ply" -p percent=50 --seed 3 >/dev/null 2>&1
  "$lab" attack noise --in "$w/t.ply" --out "$w/thin50noise.ply" -p intensity=0.0005 --seed 3 >/dev/null 2>&1
  "$lab" attack single_view --in "$w/m.ply" --out "$w/view.ply" --seed 4 >/dev/null 2>&1
  local out=$b s
  for s in m crop50 thin50noise view; do
    out="$out $s"
    for mode in --paper-resampling ""; do
      out="$out $("$lab" verify --original "$f" --record "$w/r.rec" --key-file "$work/key" \
        --suspect "$w/$s.ply" --threads 1 --quiet --json $mode 2>/dev/null |
        python3 -c 'import json, sys; print("%.1f" % json.load(sys.stdin)["log10_p_value"])' ||
        echo nan)"
    done
  done
  echo "$out"
}
export -f one
export lab work
ls "$work"/assets/*.ply | xargs -P "$(nproc)" -n 1 bash -c 'one "$0"' > "$work/results"

python3 - "$work/results" <<'EOF'
import collections, statistics, sys
rows = [l.split() for l in open(sys.argv[1]) if len(l.split()) == 13]
families = collections.defaultdict(list)
for r in rows:
    families[r[0].split("_")[0] if "_piece" in r[0] else "model"].append(r)
names = {"m": "none (the marked copy)", "crop50": "half cut by a plane",
         "thin50noise": "half removed, noise 0.0005", "view": "single view"}
threshold = -6 - 3.3
print("| assets | n | suspect (in place) | present: paper / reference | median log10 p: paper / reference |")
print("|---|---|---|---|---|")
for family in ["table", "rs1", "mug", "model"]:
    rs = families.get(family, [])
    if not rs:
        continue
    for i, c in enumerate(["m", "crop50", "thin50noise", "view"]):
        paper = [float(r[2 + 3 * i]) for r in rs]
        ref = [float(r[3 + 3 * i]) for r in rs]
        print("| %s | %d | %s | %d / %d | %.1f / %.1f |" % (
            family, len(rs), names[c], sum(x <= threshold for x in paper),
            sum(x <= threshold for x in ref), statistics.median(paper), statistics.median(ref)))
EOF
