#!/usr/bin/env bash
# HTTP status throughput while the 1 kHz loop runs, and its effect on the
# loop's ticks. See bench/README.md "Control server".
#
#   bench/http/run.sh [SECONDS] [CLIENTS]     (defaults 60, 50)
#
# env: PIN, RT_PRIO as in bench/zenoh/run.sh (lib.sh); LOAD_THREADS (tokio
#      workers of the load generator, default 1).
#
# 1. idle: pointfoot serve (external bridge, real_time) + pointfoot bridge
#    (realtime), SECONDS with nobody polling; ticks at the end.
# 2. loaded: the same, fresh processes; once the loop is active, ticks
#    (before), then CLIENTS keep-alive connections poll GET /api/v1/status for
#    SECONDS (server/examples/http_load.rs), then ticks (after).
# Beside both windows an empty 1 kHz loop (server/examples/pacer.rs, lib.sh
# start_pacer) counts the misses the machine itself causes.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/../zenoh/lib.sh"
SECS=${1:-60}
CLIENTS=${2:-50}
OUT=$ROOT/bench/out/http-$(date +%Y%m%d-%H%M%S)
mkdir -p "$OUT"
build
echo "before: $(uptime)" | tee "$OUT/uptime"
echo "PIN=${PIN:-none} RT_PRIO=${RT_PRIO:-off} SECONDS=$SECS CLIENTS=$CLIENTS" | tee "$OUT/settings"

run() {
    local dir=$1 load=$2
    mkdir -p "$dir"
    local h z
    h=$(free_port)
    z=$(free_port)
    start_server real_time "$h" "$z" "$dir"
    wait_status "$h"
    rt_prio "$SERVER_PID"
    start_bridge realtime "$z" $((SECS + 20)) "$dir"
    wait_active "$h"
    rt_prio "$BRIDGE_PID"
    sleep 2
    ticks "$h" > "$dir/ticks_before.json"
    start_pacer "$SECS" "$dir/pacer.json"
    if [ "$load" = 1 ]; then
        $(pin load) "$EX/http_load" --addr "127.0.0.1:$h" --clients "$CLIENTS" --seconds "$SECS" \
            --threads "${LOAD_THREADS:-1}" > "$dir/load.json"
    else
        sleep "$SECS"
    fi
    ticks "$h" > "$dir/ticks_after.json"
    wait "$PACER_PID" || true
    kill -INT "$BRIDGE_PID" 2>/dev/null || true
    wait "$BRIDGE_PID" || true
    kill "$SERVER_PID" 2>/dev/null || true
    wait "$SERVER_PID" 2>/dev/null || true
    tail -n 1 "$dir/bridge.out" > "$dir/bridge.json"
}
run "$OUT/idle" 0
run "$OUT/loaded" 1
echo "after: $(uptime)" | tee -a "$OUT/uptime"

python3 - "$OUT" <<'PY'
import json, os, sys
out = sys.argv[1]
load = lambda p: json.load(open(os.path.join(out, p)))
l = load("loaded/load.json")["http_load"]
print(f"\nGET /api/v1/status, {l['clients']} keep-alive clients, {l['seconds']:.1f} s: "
      f"{l['requests']} requests, {l['rps']:.0f} req/s, latency p50 {l['p50_us']:.0f} µs, "
      f"p99 {l['p99_us']:.0f} µs, max {l['max_us']:.0f} µs; errors {l['errors']}, non-200 {l['non_200']}")
print("\n| run | when | ticks | deadline misses | compute p50 µs | compute p99 µs | compute max µs | jitter p99 µs | jitter max µs |\n|---|---|---:|---:|---:|---:|---:|---:|---:|")
for run in ("idle", "loaded"):
    for when in ("before", "after"):
        t = load(f"{run}/ticks_{when}.json")
        print(f"| {run} | {when} | {t['ticks']} | {t['deadline_misses']} | {t['compute_p50_us']:.1f} | {t['compute_p99_us']:.1f} | {t['compute_max_us']:.0f} | {t['jitter_p99_us']:.0f} | {t['jitter_max_us']:.0f} |")
for run in ("idle", "loaded"):
    a, b = load(f"{run}/ticks_after.json"), load(f"{run}/ticks_before.json")
    pc = load(f"{run}/pacer.json")["pacer"]
    print(f"{run}: deadline misses during the {'load' if run == 'loaded' else 'idle window'}: {a['deadline_misses'] - b['deadline_misses']} in {a['ticks'] - b['ticks']} ticks; "
          f"the machine's empty 1 kHz loop beside it: {pc['deadline_misses']} misses in {pc['ticks']} ticks, {pc['stalled_ms']:.0f} ms stalled, jitter max {pc['jitter_max_us']:.0f} µs")
print("\n| run | RTT samples | RTT p50 µs | RTT p99 µs | RTT max µs | bridge overruns |\n|---|---:|---:|---:|---:|---:|")
for run in ("idle", "loaded"):
    try:
        b = load(f"{run}/bridge.json")["bridge"]
    except Exception:
        continue
    r = b["rtt"]
    print(f"| {run} | {r['count']} | {r['p50_us']:.0f} | {r['p99_us']:.0f} | {r['max_us']:.0f} | {b['overruns']} |")
print(f"\nraw: {out}")
PY
