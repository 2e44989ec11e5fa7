#!/usr/bin/env bash
# Run fuzz targets one after another from prebuilt binaries (fuzz/bin/), each for
# SECONDS_EACH (or the per-target override T=SECS), nice 15, fork mode so a crash is saved
# and the run goes on. Usage: run-pair.sh LOG target[=secs] ...
set -u
cd "$(dirname "$0")"
log=$1; shift
for spec in "$@"; do
  t=${spec%%=*}; secs=${spec#*=}; [ "$secs" = "$spec" ] && secs=1200
  # never past STOP_AT (epoch seconds), if set
  if [ -n "${STOP_AT:-}" ]; then
    left=$(( STOP_AT - $(date +%s) )); [ "$left" -lt "$secs" ] && secs=$left
    [ "$secs" -lt 60 ] && { echo "$(date -u +%FT%TZ) skip $t (no time)" >> "$log"; continue; }
  fi
  mkdir -p corpus/$t artifacts/$t logs
  echo "$(date -u +%FT%TZ) start $t $secs s" >> "$log"
  start=$(date +%s)
  nice -n 15 ./bin/$t corpus/$t seeds/$t -max_total_time=$secs -rss_limit_mb=2048 \
    -timeout=10 -fork=1 -ignore_crashes=1 -ignore_timeouts=1 -ignore_ooms=1 \
    -artifact_prefix=artifacts/$t/ -print_final_stats=1 > logs/$t.log 2>&1
  rc=$?
  end=$(date +%s)
  echo "$(date -u +%FT%TZ) end $t rc=$rc wall=$(( (end-start) ))s corpus=$(ls corpus/$t | wc -l) artifacts=$(ls artifacts/$t | wc -l)" >> "$log"
done
