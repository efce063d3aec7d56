#!/usr/bin/env bash
# scripts/cpu-identity.sh: whether two wavesph binaries step the CPU backend to the same bits.
#
#   bash scripts/cpu-identity.sh BASE_BINARY NEW_BINARY [WORK_DIR]
#
# Runs both binaries on the CPU backend over every scene of tests/scenes/ (200 steps, a frame
# every 20 and a checkpoint with each), the two DualSPHysics dam breaks of paper-scenes/ (40
# steps, a frame every 10) and the turbulent scenes moving-ball-wake.toml and valley.toml (20
# steps, a frame every 10), then compares every frame and checkpoint byte for byte (`cmp`; the
# statistics file holds wall times and is left out). Prints one line a scene and exits 1 when
# any output differs or a run fails. WORK_DIR defaults to a fresh folder under /tmp.
set -uo pipefail
[[ $# -ge 2 ]] || { echo "usage: $0 BASE_BINARY NEW_BINARY [WORK_DIR]" >&2; exit 2; }
for b in "$1" "$2"; do
    [[ -x "$b" ]] || { echo "error: $b is not an executable" >&2; exit 2; }
done
base="$(realpath "$1")" new="$(realpath "$2")"
work="${3:-$(mktemp -d /tmp/wavesph-identity.XXXXXX)}"
mkdir -p "$work" && work="$(realpath "$work")"
cd "$(dirname "${BASH_SOURCE[0]}")/.."

runs=()
for s in tests/scenes/*.toml; do runs+=("$s 200 20"); done
runs+=("paper-scenes/dsph-dambreak-42k.toml 40 10" "paper-scenes/dsph-dambreak-207k.toml 40 10")
runs+=("paper-scenes/moving-ball-wake.toml 20 10" "paper-scenes/valley.toml 20 10")

failed=0
for run in "${runs[@]}"; do
    read -r scene steps every <<<"$run"
    name="$(basename "$scene" .toml)"
    status=same
    for side in base new; do
        bin="$base"; [[ $side == new ]] && bin="$new"
        out="$work/$side/$name"
        rm -rf "$out"
        if ! "$bin" run "$scene" --backend cpu --steps "$steps" --every "$every" \
            --checkpoint-every 1 --out "$out" >"$work/$side-$name.log" 2>&1; then
            status="run failed ($side, $work/$side-$name.log)"
        fi
    done
    if [[ $status == same ]]; then
        files=0
        while IFS= read -r f; do
            rel="${f#"$work/base/$name/"}"
            files=$((files + 1))
            if ! cmp -s "$f" "$work/new/$name/$rel"; then
                status="differs: $rel"
                break
            fi
        done < <(find "$work/base/$name/particles" "$work/base/$name/checkpoints" -type f | sort)
        n_new=$(find "$work/new/$name/particles" "$work/new/$name/checkpoints" -type f | wc -l)
        [[ $status == same && $n_new -ne $files ]] && status="differs: $n_new files against $files"
        [[ $status == same ]] && status="same ($files files)"
    fi
    [[ $status == same* ]] || failed=1
    printf '%-40s %s\n' "$name ($steps steps)" "$status"
done
exit $failed
