#!/usr/bin/env bash
# Side-by-side: pointmark-lab against the plain SciPy baseline
# (bench/baseline_scipy.py), alternating run by run in one script so that both
# see the same machine, and the lab's 1- and 2-thread runs for the scaling
# ratios. Before any ratio is printed the baseline's patches, m and
# eigenvalues are checked against the lab's record (exit 1 if they differ).
# Prints Markdown (bench/write_doc.py baseline -- ... puts it into
# docs/performance.md).
#   bench/baseline_bench.sh [BUILD_DIR] [CLOUD.ply] [RUNS]
# Needs Debian's python3-scipy (not installed by scripts/install-deps.sh:
# no test uses it).
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build}
cloud=${2:-../shared/data/bunny.ply}
runs=${3:-5}
lab="$build/lab/pointmark-lab"
python=/usr/bin/python3
[ -x "$python" ] || python=python3
baseline=("$python" bench/baseline_scipy.py)
[ -f "$cloud" ] || cloud=tests/fixtures/bunny.ply
"$python" -c 'import numpy, scipy' 2>/dev/null || {
  echo "baseline_bench: the baseline needs NumPy and SciPy for $python (apt-get install python3-scipy)" >&2
  exit 2
}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
"$lab" keygen --out "$work/key" >/dev/null

# Runs a command once; appends "wall_s cpu_s max_rss_KB" to the file $1.
# Wall time from bash's `time` (1 ms steps): time(1)'s %e has 10 ms steps,
# 8 % of a 0.13 s verify, which moved its ratios by a whole step between runs.
timed() {
  local out=$1 wall TIMEFORMAT=%3R
  shift
  wall=$({ time /usr/bin/time -f '%U %S %M' -o "$work/time.txt" "$@" >"$work/stdout.txt" 2>"$work/stderr.txt"; } 2>&1) ||
    {
      cat "$work/stdout.txt" "$work/stderr.txt" >&2
      return 1
    }
  awk -v wall="$wall" '{printf "%s %.2f %s\n", wall, $1 + $2, $3}' "$work/time.txt" >>"$out"
}

# Median of column $2 (1 wall, 2 CPU, 3 RSS) of file $1.
median() { awk -v c="$2" '{print $c}' "$1" | sort -g | awk '{a[NR]=$1} END {print (NR%2) ? a[(NR+1)/2] : (a[NR/2]+a[NR/2+1])/2}'; }

lab_embed=("$lab" embed --in "$cloud" --out "$work/lab.ply" --key-file "$work/key" --record "$work/lab.rec" --quiet)
lab_verify=("$lab" verify --original "$cloud" --record "$work/lab.rec" --key-file "$work/key" --suspect "$work/lab.ply" --quiet)
base_embed=("${baseline[@]}" embed --in "$cloud" --out "$work/base.ply" --basis "$work/base.npz")
base_verify=("${baseline[@]}" verify --original "$cloud" --basis "$work/base.npz" --suspect "$work/base.ply")

echo "Run of $(date -u +%FT%TZ) on $(basename "$cloud"): $(nproc) cores, load average at start $(uptime | sed 's/.*load average: //'); $runs alternating runs of each."
echo

# One warm-up each (page cache, Python imports), then the alternating runs.
"${lab_embed[@]}" >/dev/null
"${base_embed[@]}" >/dev/null
for _ in $(seq "$runs"); do
  timed "$work/lab_embed" "${lab_embed[@]}"
  timed "$work/base_embed" "${base_embed[@]}"
  timed "$work/lab_embed_1" "${lab_embed[@]}" --threads 1
  timed "$work/lab_embed_2" "${lab_embed[@]}" --threads 2
done
"$python" bench/baseline_scipy.py compare --basis "$work/base.npz" --record "$work/lab.rec" >"$work/compare.txt" ||
  {
    cat "$work/compare.txt" >&2
    exit 1
  }
for _ in $(seq "$runs"); do
  timed "$work/lab_verify" "${lab_verify[@]}"
  timed "$work/base_verify" "${base_verify[@]}"
  timed "$work/lab_verify_1" "${lab_verify[@]}" --threads 1
  timed "$work/lab_verify_2" "${lab_verify[@]}" --threads 2
done
"${base_verify[@]}" | grep -q '^present' || {
  echo "baseline verify did not find its own mark" >&2
  exit 1
}

echo "Agreement (baseline_scipy.py compare): $(cat "$work/compare.txt")"
echo
echo "| step | pointmark-lab wall s | baseline wall s | ratio | lab CPU s | baseline CPU s | lab / baseline peak RSS MB |"
echo "|---|---|---|---|---|---|---|"
row() {
  local name=$1 ours=$2 theirs=$3
  local w1 w2 c1 c2 r1 r2
  w1=$(median "$work/$ours" 1) w2=$(median "$work/$theirs" 1)
  c1=$(median "$work/$ours" 2) c2=$(median "$work/$theirs" 2)
  r1=$(median "$work/$ours" 3) r2=$(median "$work/$theirs" 3)
  awk -v n="$name" -v w1="$w1" -v w2="$w2" -v c1="$c1" -v c2="$c2" -v r1="$r1" -v r2="$r2" \
    'BEGIN {printf "| %s | %.3f | %.3f | **%.2fx** | %.2f | %.2f | %d / %d |\n", n, w1, w2, w2 / w1, c1, c2, r1 / 1024, r2 / 1024}'
}
row "embed (I/O included)" lab_embed base_embed
row "verify with stored eigenvectors, ICP from the identity" lab_verify base_verify
echo
echo "| step | 1 thread wall s | 2 threads wall s | speed-up |"
echo "|---|---|---|---|"
for step in embed verify; do
  t1=$(median "$work/lab_${step}_1" 1) t2=$(median "$work/lab_${step}_2" 1)
  awk -v n="$step" -v a="$t1" -v b="$t2" 'BEGIN {printf "| %s | %.3f | %.3f | **%.2fx** |\n", n, a, b, a / b}'
done
