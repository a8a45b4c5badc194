#!/usr/bin/env bash
# Sensor → command round trip of the bridge ↔ server link against Zenoh's own
# ping/pong, in one run, on this machine. See bench/README.md "Control server".
#
#   bench/zenoh/run.sh [SECONDS]      (default 60)
#
# env: PIN=none|shared|split  (see lib.sh `pin`; default none)
#      RT_PRIO=N             SCHED_FIFO N for the server's pointfoot-rt and the
#                            bridge's bridge-physics threads (default: off)
#      LOCKSTEP_SECONDS=S    also a lockstep run (server and bridge in lockstep,
#                            no pacing: the link without the 1 kHz clocks); 0 = skip (default 20)
#
# 1. zenoh_pingpong: pong (listens) and ping (connects) at 1 kHz for SECONDS.
# 2. pointfoot serve (external bridge, real_time) + pointfoot bridge
#    (realtime) for SECONDS: the bridge's RTT summary and the server's ticks.
#    Beside 1. and 2., an empty 1 kHz loop (pacer) counts the machine's own misses.
# 3. the same in lockstep for LOCKSTEP_SECONDS.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/lib.sh"
SECS=${1:-60}
LOCK=${LOCKSTEP_SECONDS:-20}
OUT=$ROOT/bench/out/zenoh-$(date +%Y%m%d-%H%M%S)
mkdir -p "$OUT"
build
echo "before: $(uptime)" | tee "$OUT/uptime"
echo "PIN=${PIN:-none} RT_PRIO=${RT_PRIO:-off} SECONDS=$SECS" | tee "$OUT/settings"
"$EX/zenoh_pingpong" sizes > "$OUT/sizes.json"

# 1. Zenoh's own round trip.
P=$(free_port)
$(pin server) "$EX/zenoh_pingpong" pong --listen "tcp/127.0.0.1:$P" --seconds $((SECS + 45)) \
    2> "$OUT/pong.err" &
PONG=$!
PIDS+=("$PONG")
start_pacer "$SECS" "$OUT/pacer-pingpong.json"
$(pin bridge) "$EX/zenoh_pingpong" ping --connect "tcp/127.0.0.1:$P" --seconds "$SECS" \
    > "$OUT/ping.json" 2> "$OUT/ping.err"
kill "$PONG" 2>/dev/null || true
wait "$PACER_PID" || true

# 2. and 3. Bridge + server.
run_link() {
    local srv_timing=$1 br_timing=$2 secs=$3 dir=$4
    mkdir -p "$dir"
    local h z
    h=$(free_port)
    z=$(free_port)
    start_server "$srv_timing" "$h" "$z" "$dir"
    wait_status "$h"
    rt_prio "$SERVER_PID"
    start_bridge "$br_timing" "$z" "$secs" "$dir"
    sleep 1
    rt_prio "$BRIDGE_PID"
    ticks "$h" > "$dir/ticks_before.json"
    start_pacer $((secs - 2)) "$dir/pacer.json"
    wait "$PACER_PID" || true
    ticks "$h" > "$dir/ticks.json"
    wait "$BRIDGE_PID" || true
    kill "$SERVER_PID" 2>/dev/null || true
    wait "$SERVER_PID" 2>/dev/null || true
    tail -n 1 "$dir/bridge.out" > "$dir/bridge.json"
}
run_link real_time realtime "$SECS" "$OUT/realtime"
if [ "$LOCK" -gt 0 ]; then
    run_link lockstep lockstep "$LOCK" "$OUT/lockstep"
fi
echo "after: $(uptime)" | tee -a "$OUT/uptime"

python3 - "$OUT" <<'PY'
import json, os, sys
out = sys.argv[1]
def load(p):
    p = os.path.join(out, p)
    return json.load(open(p)) if os.path.exists(p) and os.path.getsize(p) else None
sizes = load("sizes.json")
pp = load("ping.json")["pingpong"]
rows = [("zenoh ping/pong, 1 kHz", pp["count"], pp["p50_us"], pp["p99_us"], pp["max_us"])]
ticks = {}
for mode in ("realtime", "lockstep"):
    b = load(f"{mode}/bridge.json")
    if b:
        r = b["bridge"]["rtt"]
        rows.append((f"bridge→server→bridge, {mode}", r["count"], r["p50_us"], r["p99_us"], r["max_us"]))
        ticks[mode] = (load(f"{mode}/ticks.json"), b["bridge"], load(f"{mode}/ticks_before.json"), load(f"{mode}/pacer.json"))
print(f"\npayloads: state {sizes['state_bytes']} B, command {sizes['command_bytes']} B; lost pings {pp['lost']} of {pp['sent']}")
print("\n| round trip | samples | p50 µs | p99 µs | max µs |\n|---|---:|---:|---:|---:|")
for name, n, p50, p99, mx in rows:
    print(f"| {name} | {n} | {p50:.0f} | {p99:.0f} | {mx:.0f} |")
if len(rows) > 1:
    rt = rows[1]
    print(f"\nrealtime / ping-pong: p50 {rt[2] / pp['p50_us']:.2f}×, p99 {rt[3] / pp['p99_us']:.2f}× (target ≤ 1.5×)")
if len(rows) > 2:
    ls = rows[2]
    print(f"lockstep / ping-pong: p50 {ls[2] / pp['p50_us']:.2f}×, p99 {ls[3] / pp['p99_us']:.2f}×")
print("\n| run | ticks | deadline misses | compute p50 µs | compute p99 µs | jitter p99 µs | jitter max µs | bridge periods | bridge overruns | rtt repeats | rtt unmatched |\n|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
for mode, (t, b, _, _) in ticks.items():
    r = b["rtt"]
    print(f"| {mode} | {t['ticks']} | {t['deadline_misses']} | {t['compute_p50_us']:.1f} | {t['compute_p99_us']:.1f} | {t['jitter_p99_us']:.0f} | {t['jitter_max_us']:.0f} | {b['periods']} | {b['overruns']} | {r['repeats']} | {r['unmatched']} |")
print("\nThe machine's baseline (an empty 1 kHz loop at the same priority, same window):")
print("\n| window | loop misses | empty-loop misses | empty-loop ticks | empty-loop stalled ms | empty-loop jitter max µs |\n|---|---:|---:|---:|---:|---:|")
pc = load("pacer-pingpong.json")
if pc:
    pc = pc["pacer"]
    print(f"| ping/pong | — | {pc['deadline_misses']} | {pc['ticks']} | {pc['stalled_ms']:.0f} | {pc['jitter_max_us']:.0f} |")
for mode, (t, _, t0, pc) in ticks.items():
    if pc and t0:
        pc = pc["pacer"]
        print(f"| {mode} | {t['deadline_misses'] - t0['deadline_misses']} | {pc['deadline_misses']} | {pc['ticks']} | {pc['stalled_ms']:.0f} | {pc['jitter_max_us']:.0f} |")
print(f"\nraw: {out}")
PY
