# Shared helpers of bench/zenoh/run.sh and bench/http/run.sh (sourced, not run).
# Every process binds or connects to 127.0.0.1 only; every Zenoh session has
# multicast and gossip scouting off (the bridge's and the server's own configs;
# see bridge-node/src/lib.rs `zenoh_config` and server/src/zenoh_link.rs).
# Every process started here is killed by its pid on exit.

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
BIN=$ROOT/target/release/pointfoot
EX=$ROOT/target/release/examples
ROBOT=$ROOT/deploy/robots/hume/hume.toml
PIDS=()

cleanup() {
    for p in "${PIDS[@]}"; do kill "$p" 2>/dev/null || true; done
    for p in "${PIDS[@]}"; do wait "$p" 2>/dev/null || true; done
}
trap cleanup EXIT

# build: the release binaries (SKIP_BUILD=1: use those already in target/release).
build() {
    [ -n "${SKIP_BUILD:-}" ] && return 0
    (cd "$ROOT" && cargo build --release -q -p pointfoot --bin pointfoot --example http_load \
            --example pacer \
        && cargo build --release -q -p pointfoot-bridge-node --example zenoh_pingpong)
}

free_port() {
    python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])'
}

# pin ROLE: the taskset prefix for a process of ROLE (bridge|server|load) under $PIN:
#   none (default): no pinning; shared: everything on CPU 0;
#   split: bridge (and ping) on CPU 0, server (and pong) on CPU 1, load generator on CPU 0.
pin() {
    case "${PIN:-none}:$1" in
        none:*) ;;
        shared:*) echo "taskset -c 0" ;;
        split:server) echo "taskset -c 1" ;;
        split:*) echo "taskset -c 0" ;;
        *) echo "PIN must be none, shared or split" >&2; exit 2 ;;
    esac
}

# start_server TIMING HTTP_PORT ZENOH_PORT DIR: `pointfoot serve` with an external bridge.
start_server() {
    local timing=$1 http=$2 zport=$3 dir=$4
    printf '[bridge]\nmode = "external"\ntiming = "%s"\n' "$timing" > "$dir/server.toml"
    $(pin server) "$BIN" serve --config "$dir/server.toml" --bridge external \
        --http "127.0.0.1:$http" --zenoh-listen "tcp/127.0.0.1:$zport" \
        > "$dir/server.out" 2> "$dir/server.err" &
    SERVER_PID=$!
    PIDS+=("$SERVER_PID")
}

# start_bridge TIMING ZENOH_PORT SECONDS DIR: `pointfoot bridge` connecting to the server.
start_bridge() {
    local timing=$1 zport=$2 secs=$3 dir=$4
    printf 'robot = "%s"\n[timing]\nmode = "%s"\n[network]\nlisten = []\nconnect = ["tcp/127.0.0.1:%s"]\n' \
        "$ROBOT" "$timing" "$zport" > "$dir/bridge.toml"
    $(pin bridge) "$BIN" bridge --config "$dir/bridge.toml" --run-for "$secs" \
        > "$dir/bridge.out" 2> "$dir/bridge.err" &
    BRIDGE_PID=$!
    PIDS+=("$BRIDGE_PID")
}

# start_pacer SECONDS FILE: the machine's baseline beside a measurement: an
# empty 1 kHz loop paced like the control loop, at the loop's SCHED_FIFO
# priority (RT_PRIO, else the server's default 80), writing its misses to FILE
# (server/examples/pacer.rs). Misses it shares with the loop are the machine's.
start_pacer() {
    "$EX/pacer" --seconds "$1" --priority "${RT_PRIO:-80}" > "$2" 2> "$2.err" &
    PACER_PID=$!
    PIDS+=("$PACER_PID")
}

# wait_status HTTP_PORT: until GET /api/v1/status answers (30 s at most).
wait_status() {
    for _ in $(seq 300); do
        curl -sf -m 2 "http://127.0.0.1:$1/api/v1/status" > /dev/null && return 0
        sleep 0.1
    done
    echo "pointfoot serve did not answer on 127.0.0.1:$1" >&2
    return 1
}

# wait_active HTTP_PORT: until the loop runs its controller (30 s at most).
wait_active() {
    for _ in $(seq 300); do
        [ "$(curl -sf -m 2 "http://127.0.0.1:$1/api/v1/status" | jq -r .mode 2>/dev/null)" = active ] && return 0
        sleep 0.1
    done
    echo "the control loop did not become active" >&2
    return 1
}

# ticks HTTP_PORT: the status's `ticks` object (tick statistics), one line.
ticks() {
    curl -sf -m 5 "http://127.0.0.1:$1/api/v1/status" | jq -c '.ticks'
}

# rt_prio PID PRIO: SCHED_FIFO PRIO for the process's `pointfoot-rt` and
# `bridge-physics` threads (when RT_PRIO is set; needs CAP_SYS_NICE).
rt_prio() {
    [ -n "${RT_PRIO:-}" ] || return 0
    local t
    for t in /proc/"$1"/task/*; do
        case "$(cat "$t/comm" 2>/dev/null)" in
            pointfoot-rt|bridge-physics) chrt -f -p "$RT_PRIO" "$(basename "$t")" || true ;;
        esac
    done
}
