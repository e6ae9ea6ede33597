#!/usr/bin/env bash
# SPDX-License-Identifier: MIT OR Apache-2.0
#
# Runs one cargo-fuzz target until its coverage stops growing: until no new edge (libFuzzer's
# `cov:`) has been found for QUIET seconds, or MAX seconds have passed. The corpus
# (fuzz/corpus/TARGET, not in the repository) is seeded, when empty, from the minimised corpus
# kept in the repository (fuzz/kept-corpus/TARGET, written by fuzz/keep-corpus.sh), the
# repository's own files, the demo's
# outputs (`cargo run --release -- demo` writes demo-out/; seeds it lacks are skipped) and small
# pictures and maps written by target/release/visphere. Prints a
# summary line at the end (edges at the start and end, seconds since the last new edge, inputs
# run) and exits 1 if the fuzzer found a crash (its input is under fuzz/artifacts/TARGET/).
#
#   fuzz/saturate.sh TARGET [QUIET_S=600] [MAX_S=3600] [-- extra libFuzzer flags]
#
# Build the targets first (`cd fuzz && cargo +nightly fuzz build`; `-s none` for a build
# without AddressSanitizer, about 2.5x the inputs a second on the picture decoders).
# SATURATE_BIN overrides the binary's folder. Each target's libFuzzer limits and dictionary
# (fuzz/dicts/) are in limits.sh.
set -euo pipefail

target=${1:?usage: fuzz/saturate.sh TARGET [QUIET_S] [MAX_S] [-- libFuzzer flags]}
quiet=${2:-600}
max=${3:-3600}
shift $(($# < 3 ? $# : 3))
[[ ${1:-} == -- ]] && shift
extra=("$@")

fuzz_dir=$(cd "$(dirname "$0")" && pwd)
root=$(dirname "$fuzz_dir")
bin_dir=${SATURATE_BIN:-$fuzz_dir/target/x86_64-unknown-linux-gnu/release}
binary=$bin_dir/$target
[[ -x $binary ]] || { echo "saturate: $binary is not built (cd fuzz && cargo +nightly fuzz build $target)" >&2; exit 2; }
corpus=$fuzz_dir/corpus/$target
artifacts=$fuzz_dir/artifacts/$target
mkdir -p "$corpus" "$artifacts"

# seed PREFIX_BYTE FILES...: copies each existing file into the corpus, behind the target's
# one-byte format selector where it has one (PREFIX_BYTE "-" for none).
seed() {
    local prefix=$1
    shift
    local file
    for file in "$@"; do
        [[ -f $file ]] || continue
        local name
        name=seed-$(basename "$file")-$prefix
        if [[ $prefix == - ]]; then
            cp "$file" "$corpus/$name"
        else
            { printf "\\x$(printf %02x "$prefix")"; cat "$file"; } > "$corpus/$name"
        fi
    done
}

if [[ -z $(ls -A "$corpus") ]]; then
    cd "$root"
    kept=$fuzz_dir/kept-corpus/$target
    if [[ -d $kept ]]; then
        cp "$kept"/* "$corpus"/ 2> /dev/null || true
        echo "saturate: $(ls -A "$corpus" | wc -l) inputs from $kept"
    fi
    demo=demo-out
    case $target in
        corners) seed - "$demo"/*corners.json examples/python/aruco_fisheye_truth.json ;;
        # Truth sidecars: the example's, and those `visphere render` writes of the room with
        # dictionary markers in it (wall markers alone carry codes; dictionary ones, ids).
        scene_truth)
            seed - examples/python/aruco_fisheye_truth.json
            if [[ -x target/release/visphere ]]; then
                tmp=$(mktemp -d)
                printf 'model = "universal"\nk = 0.0\nfov_deg = 200\nwidth = 31\nheight = 23\n' > "$tmp/lens.toml"
                printf '[[marker]]\nfamily = "aruco:4x4_50"\nid = 7\nside = 0.2\ncentre = [0.5, 0.2, 2.0]\n' > "$tmp/markers.toml"
                target/release/visphere --device cpu render --view "$tmp/lens.toml" \
                    -o "$tmp/room.png" > /dev/null 2>&1 || true
                target/release/visphere --device cpu render --view "$tmp/lens.toml" \
                    --markers "$tmp/markers.toml" -o "$tmp/markers.png" > /dev/null 2>&1 || true
                seed - "$tmp"/*.truth.json
                rm -rf "$tmp"
            fi ;;
        poses)
            # A pose file is what `visphere pose` writes: solve the demo's corners for one.
            if [[ -x target/release/visphere && -f $demo/fisheye-200-corners.json ]]; then
                target/release/visphere --device cpu pose --lens "$demo/fisheye-200.toml" \
                    --corners "$demo/fisheye-200-corners.json" --marker-size 0.15 \
                    -o "$corpus/seed-poses.json" --overwrite 2> /dev/null || true
            fi
            seed - tests/fixtures/compare/expected.json ;;
        # fuzz/seeds/: a small lens file of every model (and views of them, turned, facing a
        # marker): the repository's and the demo's own files are universal and KB4 lenses only.
        lens_file | detection_views)
            seed - luts/*.toml "$demo"/*.toml examples/python/fisheye_200.toml fuzz/seeds/lens/*.toml ;;
        # The layout's lens files (its kept corpus) are this target's too.
        detection_lens)
            seed - fuzz/seeds/lens/*.toml fuzz/kept-corpus/detection_views/* ;;
        view_file) seed - "$demo"/view-*.toml luts/*.toml fuzz/seeds/view/*.toml fuzz/seeds/lens/*.toml ;;
        marker_file)
            printf '[[marker]]\nfamily = "aruco:4x4_50"\nid = 7\nside = 0.2\ncentre = [0.5, 0.2, 2.0]\nroll_deg = 15\n\n[[marker]]\nfamily = "apriltag:36h11"\nid = 3\nside = 0.3\ncentre = [-1.0, 0.0, 1.5]\nrvec = [0.1, 2.9, 0.2]\n' > "$corpus/seed-markers.toml" ;;
        calibration) seed - tests/fixtures/calibrations/*/*.{yaml,yml,json} "$demo"/gopro-hero8-wide.json fuzz/seeds/calibration/*.json ;;
        picture)
            seed 1 tests/fixtures/compare/*.png examples/python/aruco_fisheye.png
            seed 3 luts/equidistant-200-256x256-half.exr
            # TIFF layouts the `image` crate refuses and src/io/tiff.rs reads (fuzz/seeds/README.md).
            seed 2 fuzz/seeds/picture/*.tif
            # Small JPEG, TIFF and PNG seeds, rendered by visphere itself through a 31 x 23 view
            # (an odd pixel count: libFuzzer's 8-bit edge counters wrap at 256, so code run once a
            # pixel of a 32 x 24 picture, 768 times, counts as never run).
            if [[ -x target/release/visphere ]]; then
                tmp=$(mktemp -d)
                printf 'model = "universal"\nk = 0.5\nfov_deg = 180\nwidth = 31\nheight = 23\n' > "$tmp/lens.toml"
                for ext in jpg tif png; do
                    target/release/visphere --device cpu render --view "$tmp/lens.toml" \
                        -o "$tmp/room.$ext" --overwrite > /dev/null 2>&1 || true
                done
                seed 0 "$tmp"/room.jpg
                seed 2 "$tmp"/room.tif
                seed 1 "$tmp"/room.png
                rm -rf "$tmp"
            fi ;;
        vector_map | remap_maps | sampling)
            # Small maps written by visphere itself (the 256 x 256 files in luts/ are 180-330 KB,
            # which slows every mutation): a 31 x 31 200-degree fisheye's vector map, and its remap
            # into a 63 x 47 pinhole view (the size the target reads) as .npy, PGM pair, LUT
            # PNG and ST map EXR; odd texel counts, as for the pictures above. sampling gets the
            # ST map and the .npy's body as raw f32 positions, one seed a filter, beside the
            # homographies of fuzz/seeds/sampling/.
            if [[ -x target/release/visphere ]]; then
                tmp=$(mktemp -d)
                printf 'model = "universal"\nk = 0.0\nfov_deg = 200\nwidth = 31\nheight = 31\n' > "$tmp/lens.toml"
                printf 'model = "universal"\nk = 1.0\nfov_deg = 90\nwidth = 63\nheight = 47\n' > "$tmp/view.toml"
                v=(target/release/visphere --device cpu)
                {
                    "${v[@]}" bake --lens "$tmp/lens.toml" -o "$tmp/map.exr"
                    "${v[@]}" bake --lens "$tmp/lens.toml" -o "$tmp/map.png"
                    "${v[@]}" bake --lens "$tmp/lens.toml" --view "$tmp/view.toml" -o "$tmp/remap.npy"
                    "${v[@]}" bake --lens "$tmp/lens.toml" --view "$tmp/view.toml" -o "$tmp/remap.pgm"
                    "${v[@]}" lut --lens "$tmp/lens.toml" --view "$tmp/view.toml" -o "$tmp/lut.png"
                    "${v[@]}" bake --lens "$tmp/lens.toml" --view "$tmp/view.toml" -o "$tmp/st.exr"
                } > /dev/null 2>&1 || true
                if [[ $target == vector_map ]]; then
                    seed 0 "$tmp"/map.exr
                    seed 1 "$tmp"/map.png
                elif [[ $target == sampling ]]; then
                    # The selector modulo 3: 0 an ST map, 1 raw positions, 2 a homography; over
                    # 3, modulo 4: the filter.
                    for filter in 0 1 2 3; do
                        seed $((filter * 3)) "$tmp"/st.exr
                        [[ -f $tmp/remap.npy ]] && tail -c +129 "$tmp"/remap.npy > "$tmp/raw-$filter"
                        seed $((filter * 3 + 1)) "$tmp/raw-$filter"
                    done
                    seed - fuzz/seeds/sampling/*.bin
                else
                    seed 0 "$tmp"/remap.npy
                    [[ -f $tmp/remap_x.pgm ]] && cat "$tmp"/remap_x.pgm "$tmp"/remap_y.pgm > "$tmp/remap-xy.pgm"
                    seed 1 "$tmp"/remap-xy.pgm
                    seed 2 "$tmp"/lut.png
                fi
                rm -rf "$tmp"
            fi ;;
        candidates) ;; # its inputs are a size and grey levels: it starts from nothing
    esac
    echo "saturate: seeded $target with $(ls -A "$corpus" | wc -l) files"
fi

flags=(-artifact_prefix="$artifacts/" -print_final_stats=1)
source "$fuzz_dir/limits.sh"
flags+=("${target_limits[@]}")

log=$(mktemp "${TMPDIR:-/tmp}/saturate-$target.XXXXXX.log")
"$binary" "${flags[@]}" "${extra[@]}" "$corpus" > "$log" 2>&1 &
fuzzer=$!
trap 'kill "$fuzzer" 2> /dev/null || true' EXIT

# The largest `cov:` so far, from libFuzzer's status lines (INITED, NEW, REDUCE, pulse).
# (No status line yet, while a large corpus loads, is 0, not grep's failure under pipefail.)
edges() { { grep -o 'cov: [0-9]*' "$log" || true; } | awk '{ if ($2 > m) m = $2 } END { print m + 0 }'; }

# SIGTERM to this script (`kill`), or SIGINT (Ctrl-C; a script started in the background by
# another script ignores it, as bash starts such jobs), ends the run as MAX_S would, reported as
# stopped by hand; the sleep runs in the background so that the signal is seen at once.
stop_requested=0
trap 'stop_requested=1' INT TERM

start=$SECONDS
first=
best=0
last_new=$start
while kill -0 "$fuzzer" 2> /dev/null; do
    sleep 5 &
    wait $! || true
    ((stop_requested)) && break
    now=$(edges)
    if [[ -z $first ]] && grep -q INITED "$log"; then
        first=$now
        best=$now
        last_new=$SECONDS
    elif ((now > best)); then
        best=$now
        last_new=$SECONDS
    fi
    elapsed=$((SECONDS - start))
    if [[ -n $first ]] && ((SECONDS - last_new >= quiet)); then
        break
    fi
    ((elapsed >= max)) && break
done
stopped_by_us=0
if kill -0 "$fuzzer" 2> /dev/null; then
    stopped_by_us=1
    kill -INT "$fuzzer" 2> /dev/null || true
    wait "$fuzzer" 2> /dev/null || true
else
    wait "$fuzzer" 2> /dev/null || true
fi
trap - EXIT
runs=$({ grep -o '^#[0-9]*' "$log" || true; } | tail -1 | tr -d '#')
elapsed=$((SECONDS - start))
quiet_for=$((SECONDS - last_new))
verdict=saturated
# A signal to the fuzzer itself (libFuzzer then writes "run interrupted") or to this script.
if ((stop_requested)) || { ((stopped_by_us == 0)) && grep -q 'run interrupted' "$log"; }; then
    verdict="stopped by hand (a signal)"
elif ((stopped_by_us == 0)); then
    verdict="the fuzzer stopped on its own"
elif ((quiet_for < quiet)); then
    verdict="not saturated (stopped at MAX_S)"
fi
echo "saturate: $target: ${elapsed} s, ${runs:-0} inputs, edges ${first:-?} -> $best, none new for the last ${quiet_for} s: $verdict; log $log"
if ((stopped_by_us == 0)) && grep -q -E 'ERROR: libFuzzer|SUMMARY: AddressSanitizer|panicked at' "$log"; then
    echo "saturate: $target found a crash: see $log and $artifacts" >&2
    exit 1
fi

# A campaign run on another build (SATURATE_BIN, e.g. one without AddressSanitizer) has its
# whole corpus run once more through the default (sanitized) build, where that is built.
asan_binary=$fuzz_dir/target/x86_64-unknown-linux-gnu/release/$target
if [[ $bin_dir != "$(dirname "$asan_binary")" && -x $asan_binary ]]; then
    replay=${log%.log}-replay.log
    if "$asan_binary" "${flags[@]}" -runs=0 "$corpus" > "$replay" 2>&1; then
        echo "saturate: $target: its $(ls -A "$corpus" | wc -l) corpus inputs run clean through the sanitized build; log $replay"
    else
        echo "saturate: $target: the sanitized build failed on the corpus: see $replay and $artifacts" >&2
        exit 1
    fi
fi
