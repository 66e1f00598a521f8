#!/usr/bin/env bash
# The paper's §6.2 study with large steps: lambda_0, lambda_3 and lambda_100 to phi = 0.97,
# dynamic at the paper's 2 m/s, adaptive Δt from 20 µs, 2 threads; then the fits and
# Figs. 10-15 with the three λ overlaid. Run from the repository root:
#     examples/compaction/results/run.sh [work directory [λ ...]]
# (default /tmp/softgrain-study and all of 0 3 100; naming some λ reruns only those and
# redoes the fits and figures from the runs in the work directory).
# The runs' full outputs (ParaView frames, checkpoints) stay in the work directory; this
# directory keeps each run's series.csv, analysis.json, run.log (its retried steps and last
# progress lines) and the figures.
set -euo pipefail
here=examples/compaction/results
work=${1:-/tmp/softgrain-study}
shift || true
lambdas=${*:-0 3 100}
mkdir -p "$work"
for lam in $lambdas; do
    extra=()
    # Nearly incompressible grains need more Newton iterations at 20 µs: with the default 25
    # its first retries are Newton failures on single grains and it spends most steps at 2.5-5 µs.
    if [ "$lam" = 100 ]; then extra=(--set solver.newton_max_iterations=60); fi
    start=$SECONDS
    .venv/bin/softgrain run examples/compaction/lambda_$lam.toml \
        -o "$work/lambda_$lam" --overwrite --threads 2 \
        --set time.dt=2e-5 --set output.every=1 --set output.vtk_every=50 ${extra[@]+"${extra[@]}"} \
        2>&1 | tee "$work/lambda_$lam.log" | tail -n 3
    echo "lambda_$lam: $((SECONDS - start)) s wall" | tee -a "$work/lambda_$lam.log"
done
.venv/bin/softgrain analyse "$work"/lambda_0 "$work"/lambda_3 "$work"/lambda_100 | tee "$work/analysis.txt"
.venv/bin/softgrain plot -o "$here" "$work"/lambda_0 "$work"/lambda_3 "$work"/lambda_100
for lam in 0 3 100; do
    mkdir -p "$here/lambda_$lam"
    cp "$work/lambda_$lam/series.csv" "$work/lambda_$lam/analysis.json" "$here/lambda_$lam/"
    { grep "^retried" "$work/lambda_$lam.log" || true; grep -v "^retried" "$work/lambda_$lam.log" | tail -n 4; } \
        > "$here/lambda_$lam/run.log"
done
cp "$work/analysis.txt" "$here/analysis.txt"
