#!/usr/bin/env bash
# Runs in.shear_bench on 1 core and on 2 MPI ranks, with `neighbor multi` and `bin`,
# and prints steps/s (and grain-steps/s) for each.
#   ./run.sh [PACKING.data]           (default: shear_ref.data, the small test case)
# Environment: LMP (default lmp), NSTEPS (5000), WARMUP (1000), RATE (2.4e-3),
#              NPS ("1 2"), STYLES ("multi bin"), OUTDIR (default: a fresh temp dir).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
data="$(realpath "${1:-$here/shear_ref.data}")"
LMP="${LMP:-lmp}"
NSTEPS="${NSTEPS:-5000}"
WARMUP="${WARMUP:-1000}"
RATE="${RATE:-2.4e-3}"
NPS="${NPS:-1 2}"
STYLES="${STYLES:-multi bin}"
OUTDIR="${OUTDIR:-$(mktemp -d /tmp/lammps-bench.XXXXXX)}"
mkdir -p "$OUTDIR"
export OMP_NUM_THREADS=1
"$LMP" -h | sed -n 2p
echo "data: $data  warm-up $WARMUP  timed $NSTEPS steps  rate $RATE  logs in $OUTDIR"
printf '%-6s %-6s %8s %12s %14s %10s\n' ranks style N steps/s grain-steps/s loop_s
for np in $NPS; do
  for style in $STYLES; do
    log="$OUTDIR/np${np}_${style}.log"
    if [ "$np" = 1 ]; then launch=("$LMP")
    else launch=(mpirun --allow-run-as-root --oversubscribe -np "$np" "$LMP"); fi
    (cd "$here" && "${launch[@]}" -in in.shear_bench -log "$log" -screen none \
        -var data "$data" -var nstyle "$style" -var rate "$RATE" \
        -var warmup "$WARMUP" -var nsteps "$NSTEPS")
    loop=$(grep '^Loop time of' "$log" | tail -1)
    secs=$(awk '{print $4}' <<<"$loop")
    natoms=$(awk '{print $(NF-1)}' <<<"$loop")
    steps=$(awk '{print $9}' <<<"$loop")
    awk -v np="$np" -v st="$style" -v n="$natoms" -v s="$secs" -v k="$steps" \
      'BEGIN { printf "%-6s %-6s %8d %12.1f %14.4g %10.3f\n", np, st, n, k/s, n*k/s, s }'
  done
done
