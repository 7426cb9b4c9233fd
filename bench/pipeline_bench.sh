#!/usr/bin/env bash
# Whole-process timings of the lab CLI with /usr/bin/time -v: embed and verify
# of the bunny, and embedding at growing sizes with the fitted growth
# exponent. Prints Markdown tables (bench/write_doc.py pipeline -- ... puts
# them into docs/performance.md).
#   bench/pipeline_bench.sh [BUILD_DIR] [DATA_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build}
data=${2:-../shared/data}
lab="$build/lab/pointmark-lab"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
bunny="$data/bunny.ply"
[ -f "$bunny" ] || bunny=tests/fixtures/bunny.ply
"$lab" keygen --out "$work/key"

# Runs a command 3 times; prints "median_wall_s max_rss_MB" of the runs.
measure() {
  local walls=() rss=0
  for _ in 1 2 3; do
    /usr/bin/time -v "$@" >/dev/null 2>"$work/time.txt" || { cat "$work/time.txt" >&2; return 1; }
    walls+=("$(awk -F': ' '/Elapsed \(wall clock\)/ {n=split($2,a,":"); s=0; for(i=1;i<=n;i++) s=s*60+a[i]; print s}' "$work/time.txt")")
    local r
    r=$(awk -F': ' '/Maximum resident set size/ {print $2}' "$work/time.txt")
    [ "$r" -gt "$rss" ] && rss=$r
  done
  local median
  median=$(printf '%s\n' "${walls[@]}" | sort -g | sed -n 2p)
  echo "$median $((rss / 1024))"
}

echo "Run of $(date -u +%FT%TZ), $(nproc) cores, load average at start: $(uptime | sed 's/.*load average: //'):"
echo
echo "| step | wall s (median of 3) | peak RSS MB |"
echo "|---|---|---|"
read -r t m < <(measure "$lab" embed --in "$bunny" --out "$work/marked.ply" --key-file "$work/key" --record "$work/rec" --quiet)
echo "| embed bunny 56/3/10 (I/O included) | $t | $m |"
read -r t m < <(measure "$lab" verify --original "$bunny" --record "$work/rec" --key-file "$work/key" --suspect "$work/marked.ply" --quiet)
echo "| verify bunny with stored eigenvectors | $t | $m |"
echo

echo "| points | source | embed wall s | peak RSS MB |"
echo "|---|---|---|---|"
# Median-split patches have between S and 2S points (S = 1680 for 56/3/10),
# so the patch size, and with it the time per point, jumps with the cloud
# size: 100k points make 32 patches of ~3125, 1M make 512 of ~1953. The growth
# exponent is fitted on sizes n = 1M / 2^j, whose patches all have ~1953 points.
fit=()
for n in 100000 125000 250000 300000 500000 1000000; do
  python3 bench/tile_cloud.py "$bunny" "$n" "$work/tiled.ply"
  read -r t m < <(measure "$lab" embed --in "$work/tiled.ply" --out "$work/tiled-marked.ply" --key-file "$work/key" --record "$work/tiled.rec" --quiet)
  echo "| $n | bunny tiled | $t | $m |"
  case $n in 125000 | 250000 | 500000 | 1000000) fit+=("$n $t") ;; esac
done
if [ -f "$data/table_scene_lms400.ply" ]; then
  read -r t m < <(measure "$lab" embed --in "$data/table_scene_lms400.ply" --out "$work/table.ply" --key-file "$work/key" --record "$work/table.rec" --quiet)
  echo "| 460400 | table_scene_lms400 | $t | $m |"
fi
echo
# Least-squares slope of log(time) against log(points) over the tiled sizes:
# 1 means time grows linearly with the number of points.
printf '%s\n' "${fit[@]}" | awk '{x=log($1); y=log($2); n++; sx+=x; sy+=y; sxx+=x*x; sxy+=x*y}
  END {printf "fitted exponent (time ~ points^k, 125k to 1M, equal patch sizes): k = %.3f\n", (n*sxy-sx*sy)/(n*sxx-sx*sx)}'
