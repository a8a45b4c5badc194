#!/usr/bin/env bash
# Side-by-side timing of pointfoot-model (Rust) and Pinocchio (C++) on the
# same URDF and the same states, in one run.
#
#   bench/pinocchio/run.sh [PYTHON]
#
# PYTHON (or $PYTHON) is a Python with the `pin` wheel (default
# target/venv/bin/python). The C++ program is compiled against the headers and
# libraries that wheel ships under site-packages/cmeel.prefix; the header-only
# build dependencies the wheel leaves out (Eigen, urdfdom headers) are
# pip-installed into that Python's environment when missing.
#
# Environment: ROUNDS (default 3) alternating Rust/C++ rounds, the table keeps
# each side's fastest median; BENCH_SAMPLES (default 301) samples per routine;
# URDF (default deploy/robots/hume/hume.urdf); OUT (default bench/out).
#
# Flags: both sides target the default x86-64 baseline (no -march=native:
# the wheel's URDF parser is built for the baseline and its Eigen alignment
# must match). C++: g++ -std=c++17 -O3 -DNDEBUG plus the wheel's interface
# definitions. Rust: cargo's bench profile (release, see the root Cargo.toml).
set -euo pipefail

die() { echo "bench/pinocchio/run.sh: $*" >&2; exit 1; }

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
cd "$root"
py="${1:-${PYTHON:-target/venv/bin/python}}"
rounds="${ROUNDS:-3}"
urdf="${URDF:-deploy/robots/hume/hume.urdf}"
out="${OUT:-bench/out}"
cxx="${CXX:-g++}"

[[ -x "$py" ]] || command -v "$py" >/dev/null 2>&1 ||
    die "no Python at '$py' (pass one with the pin wheel as argument or \$PYTHON)"
[[ -f "$urdf" ]] || die "no URDF at $urdf"
[[ "$rounds" =~ ^[1-9][0-9]*$ ]] || die "ROUNDS must be a positive integer, got '$rounds'"
command -v "$cxx" >/dev/null 2>&1 || die "no C++ compiler '$cxx' (set \$CXX)"
command -v cargo >/dev/null 2>&1 || die "cargo not found"
mkdir -p "$out"

pin_version="$("$py" -c 'import pinocchio; print(pinocchio.__version__)' 2>/dev/null)" ||
    die "'$py' cannot import pinocchio (pip install pin)"
prefix="$("$py" -c 'import os, sysconfig, cmeel.consts as c; print(os.path.join(sysconfig.get_paths()["purelib"], c.CMEEL_PREFIX))')" ||
    die "cannot locate the cmeel prefix of '$py'"
[[ -d "$prefix/include/pinocchio" && -f "$prefix/lib/libpinocchio_parsers.so" ]] ||
    die "no Pinocchio headers/libraries under $prefix"

if [[ ! -d "$prefix/include/eigen3/Eigen" || ! -f "$prefix/include/urdfdom_headers/urdf_model/model.h" ]]; then
    echo "installing the header-only build dependencies of the pin wheel (Eigen, urdfdom headers)" >&2
    "$py" -m pip install --quiet "cmeel-eigen==3.4.1" "cmeel-urdfdom-headers==3.0.0" ||
        die "pip could not install cmeel-eigen / cmeel-urdfdom-headers"
fi

# The wheel's CMake interface definitions (pinocchio_headers, pinocchio_parsers).
defs=(-DBOOST_MPL_LIMIT_LIST_SIZE=30 -DBOOST_MPL_LIMIT_VECTOR_SIZE=30
    -DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS -DBOOST_FUSION_INVOKE_MAX_ARITY=12
    -DPINOCCHIO_WITH_URDFDOM -DPINOCCHIO_URDFDOM_HEADERS_MAJOR_VERSION=3
    -DPINOCCHIO_URDFDOM_HEADERS_MINOR_VERSION=0 -DPINOCCHIO_URDFDOM_HEADERS_PATCH_VERSION=0)
cxxflags=(-std=c++17 -O3 -DNDEBUG)
src=bench/pinocchio/pinocchio_bench.cpp
exe="$out/pinocchio_bench"
cmd=("$cxx" "${cxxflags[@]}" "${defs[@]}" -I"$prefix/include" -I"$prefix/include/eigen3"
    -I"$prefix/include/urdfdom_headers" "$src" -o "$exe"
    -L"$prefix/lib" -Wl,-rpath,"$prefix/lib" -lpinocchio_parsers -lpinocchio_default -lurdfdom_model)
stamp="$(printf '%s\n' "${cmd[*]}" "$pin_version" | cat - "$src" | sha256sum | cut -d' ' -f1)"
if [[ ! -x "$exe" || "$(cat "$exe.stamp" 2>/dev/null)" != "$stamp" ]]; then
    echo "compiling $src against Pinocchio $pin_version (several minutes)..." >&2
    "${cmd[@]}" || die "C++ compilation failed: ${cmd[*]}"
    echo "$stamp" >"$exe.stamp"
fi

echo "building the Rust benchmark (bench profile = release)..." >&2
rust_exe="$(cargo bench -p pointfoot-model --bench dynamics --no-run --message-format=json 2>"$out/cargo.log" |
    "$py" -c 'import json, sys
exe = [m["executable"] for m in map(json.loads, sys.stdin)
       if m.get("reason") == "compiler-artifact" and m.get("executable") and m["target"]["name"] == "dynamics"]
print(exe[-1] if exe else "")')" || true
[[ -n "$rust_exe" && -x "$rust_exe" ]] || { cat "$out/cargo.log" >&2; die "cargo could not build the dynamics bench"; }

states="$out/states.txt"
export BENCH_SAMPLES="${BENCH_SAMPLES:-301}"
for r in $(seq 1 "$rounds"); do
    echo "round $r/$rounds" >&2
    POINTFOOT_BENCH_URDF="$urdf" POINTFOOT_BENCH_SIDE_BY_SIDE="$states" "$rust_exe" >"$out/rust.$r.tsv" ||
        die "the Rust benchmark failed"
    "$exe" "$urdf" "$states" >"$out/cpp.$r.tsv" || die "the C++ benchmark failed"
done

"$py" - "$out" "$rounds" <<'EOF'
import sys

out, rounds = sys.argv[1], int(sys.argv[2])

def load(side):
    best, checksum = {}, None
    order = []
    for r in range(1, rounds + 1):
        for line in open(f"{out}/{side}.{r}.tsv"):
            name, value = line.rstrip("\n").split("\t")
            if name == "checksum":
                checksum = float(value)
                continue
            if name not in best:
                order.append(name)
            best[name] = min(best.get(name, float("inf")), float(value))
    return best, checksum, order

rust, rust_sum, order = load("rust")
cpp, cpp_sum, cpp_order = load("cpp")
if rust_sum is None or cpp_sum is None:
    sys.exit("missing checksum line")
rel = abs(rust_sum - cpp_sum) / max(1.0, abs(cpp_sum))
if rel > 1e-9:
    sys.exit(f"the two sides disagree on the control tick: checksum {rust_sum!r} vs {cpp_sum!r}")

# (Rust routine, Pinocchio counterpart): same name, plus the two tick forms.
pairs = [(n, n) for n in order if n in cpp]
pairs += [("control_tick", "control_tick_all_terms"), ("control_tick_separate", "control_tick")]
lines = ["| Rust routine | Pinocchio counterpart | Rust (ns) | Pinocchio C++ (ns) | Rust / Pinocchio |",
         "|---|---|---:|---:|---:|"]
for r, c in pairs:
    if r in rust and c in cpp:
        lines.append(f"| {r} | {c} | {rust[r]:.0f} | {cpp[c]:.0f} | {rust[r] / cpp[c]:.2f} |")
table = "\n".join(lines)
open(f"{out}/table.md", "w").write(table + "\n")
print(table)
best_pin = min(cpp["control_tick"], cpp.get("control_tick_all_terms", float("inf")))
ratio = rust["control_tick"] / best_pin
print(f"\ncontrol tick: Rust {rust['control_tick']:.0f} ns, fastest Pinocchio form {best_pin:.0f} ns, "
      f"ratio {ratio:.2f} (target <= 1.00: {'met' if ratio <= 1.0 else 'MISSED'}); checksums agree to {rel:.1e}")
EOF
