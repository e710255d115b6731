#!/usr/bin/env bash
# Reproduce the paper's Tables 1-4: examples 5.1-5.4, rotations on and off, 10 packs each
# (80 packs), then the report (tables.md, phi.png, snapshots.png) in results/.
# Resumable: rerun after an interruption and only the missing packs run.
#   bash workflows/paper/run.sh [WORKERS]
set -euo pipefail
cd "$(dirname "$0")/../.."
workers=${1:-2}
mkdir -p out
pypack study workflows/paper/study.toml -o out/paper.nc --workers "$workers" --resume
pypack report out/paper.nc -o workflows/paper/results
