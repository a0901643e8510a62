#!/bin/bash
# Two daemon builds under the stack's publisher at once, so that both see the same load:
# the CPU (task-clock) and context switches of each one's owner, gateway and publisher over
# the same window. Used for BENCHMARKS.md, "Where the daemon's CPU per batch goes".
#
# usage: docs/bench/side-by-side.sh SECONDS "BIN_A [serve args]" "BIN_B [serve args]"
# (needs perf; each BIN is a `frametree` binary, e.g. a copy of target/release/frametree)
set -eu
seconds=$1
read -r -a a <<<"$2"
read -r -a b <<<"$3"
dir=$(mktemp -d)

start() { # BIN ROOT [serve args]: prints "owner gateway publisher"
    local bin=$1 root=$2
    shift 2
    "$bin" serve --service "$root" --no-state "$@" >"$dir/serve-$root.log" 2>&1 &
    local owner=$!
    sleep 1.5
    local gateway
    gateway=$(pgrep -P "$owner")
    "$bin" bench-peer stack-publisher --system frametree --root "$root" --out "$dir/pub-$root.json" \
        >"$dir/pub-$root.log" 2>&1 &
    local publisher=$!
    sleep 2
    echo "$owner $gateway $publisher"
}

read -r oa ga pa < <(start "${a[0]}" "sbs-a-$$" "${a[@]:1}")
read -r ob gb pb < <(start "${b[0]}" "sbs-b-$$" "${b[@]:1}")
for p in "$oa" "$ga" "$pa" "$ob" "$gb" "$pb"; do
    perf stat -x, -e task-clock,context-switches -p "$p" -- sleep "$seconds" 2>"$dir/stat.$p" &
done
wait
ms() { grep task-clock "$dir/stat.$1" | cut -d, -f1; }
cs() { grep context "$dir/stat.$1" | cut -d, -f1; }
echo "A ${a[*]}: owner $(ms "$oa") gateway $(ms "$ga") publisher $(ms "$pa") ms; switches $(cs "$oa") $(cs "$ga") $(cs "$pa")"
echo "B ${b[*]}: owner $(ms "$ob") gateway $(ms "$gb") publisher $(ms "$pb") ms; switches $(cs "$ob") $(cs "$gb") $(cs "$pb")"
kill "$pa" "$pb"
sleep 0.3
kill "$oa" "$ob"
wait 2>/dev/null || true
rm -rf "$dir"
