#!/usr/bin/env bash
# SPDX-License-Identifier: MIT OR Apache-2.0
#
# Keeps a target's corpus in the repository: merges the working corpus (fuzz/corpus/TARGET,
# git-ignored, lost with the machine) and the corpus kept so far (fuzz/kept-corpus/TARGET) into
# the smallest set of inputs that reaches the same coverage (libFuzzer's -merge=1), which then
# replaces fuzz/kept-corpus/TARGET. saturate.sh seeds an empty working corpus from it, so a
# campaign on a fresh machine goes on where the last one stopped. Refuses a kept corpus over
# MAX_KB (default 4096) of files, or any input over 256 KB, rather than bloat the repository
# (text inputs, the most, compress several times over in git's packs).
#
#   fuzz/keep-corpus.sh TARGET [MAX_KB] [MAX_LEN]
#
# MAX_LEN, where given, is libFuzzer's -max_len for the merge: only each input's first MAX_LEN
# bytes are kept. For the picture decoders, whose working corpus holds whole pictures (the
# `picture` target's minimised corpus was 44.6 MB; at MAX_LEN 8192, 3.1 MB reaching 9,298 of
# its 9,340 edges).
#
# Runs the default (sanitized) build; SATURATE_BIN overrides the binary's folder, as for
# saturate.sh. The kept inputs are mutations of the repository's own files and of the
# calibration fixtures (tests/fixtures/calibrations/LICENSES.md: CC0, BSD-3-Clause and this
# project's licence); fuzz/kept-corpus/README.md says so.
set -euo pipefail

target=${1:?usage: fuzz/keep-corpus.sh TARGET [MAX_KB]}
max_kb=${2:-4096}
max_len=${3:-}
fuzz_dir=$(cd "$(dirname "$0")" && pwd)
bin_dir=${SATURATE_BIN:-$fuzz_dir/target/x86_64-unknown-linux-gnu/release}
binary=$bin_dir/$target
[[ -x $binary ]] || { echo "keep-corpus: $binary is not built (cd fuzz && cargo +nightly fuzz build $target)" >&2; exit 2; }
corpus=$fuzz_dir/corpus/$target
kept=$fuzz_dir/kept-corpus/$target
mkdir -p "$corpus" "$kept"
source "$fuzz_dir/limits.sh"

merged=$(mktemp -d "$fuzz_dir/kept-corpus/.$target.XXXXXX")
# A snapshot of the working corpus: a fuzzer still running on it replaces inputs as it reduces
# them, and the merge stops at the first that has gone.
snapshot=$(mktemp -d "${TMPDIR:-/tmp}/keep-corpus-$target.XXXXXX")
trap 'rm -rf "$merged" "$snapshot"' EXIT
cp -r "$corpus"/. "$snapshot"/ 2> /dev/null || true
log=$(mktemp "${TMPDIR:-/tmp}/keep-corpus-$target.XXXXXX.log")
# A slow or crashing input is written beside the log, not into the current folder.
length=()
[[ -n $max_len ]] && length=(-max_len="$max_len")
if ! "$binary" "${target_limits[@]}" "${length[@]}" -artifact_prefix="${log%.log}-" -merge=1 "$merged" "$kept" "$snapshot" > "$log" 2>&1; then
    echo "keep-corpus: $target: the merge failed (a crash in the corpus?): see $log" >&2
    exit 1
fi
files=$(ls -A "$merged" | wc -l)
kb=$(du -sk --apparent-size "$merged" | cut -f1)
largest=$(find "$merged" -type f -printf '%s\n' | sort -n | tail -1)
if ((kb > max_kb)) || ((${largest:-0} > 262144)); then
    echo "keep-corpus: $target: the minimised corpus is $files inputs, $kb KB, the largest ${largest:-0} bytes: over the limit (MAX_KB $max_kb, 256 KB an input); nothing kept" >&2
    exit 1
fi
before=$(ls -A "$kept" | wc -l)
# The old set moves aside before the new one moves in, each a rename: a kill between them
# leaves both sets whole, never a half-deleted one.
old=$(mktemp -d "$fuzz_dir/kept-corpus/.$target-old.XXXXXX")
mv "$kept" "$old/set"
mv "$merged" "$kept"
rm -rf "$old"
echo "keep-corpus: $target: $before kept + $(ls -A "$snapshot" | wc -l) working inputs -> $files inputs, $kb KB in $kept; log $log"
