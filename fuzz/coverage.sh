#!/usr/bin/env bash
# SPDX-License-Identifier: MIT OR Apache-2.0
#
# Which of visphere's own functions a target's corpus reaches: runs the corpus once through the
# sanitized build with libFuzzer's -print_coverage=1 (it needs the sanitizer's symbolizer, so not
# a `-s none` build) and prints, for the functions of the repository's src/ linked into the
# target, how many the corpus entered and their edges covered, then every function it never
# entered. A saturation run only says the fuzzer stopped finding edges; this says where it never
# went (a model no seed or dictionary word leads to, say). Edges under AddressSanitizer include
# the never-taken report branches of its checks, so a function's share covered is low even when
# every line runs; the list of functions never entered is the part to read. The edge counters
# are 8 bits and wrap: code an input runs a multiple of 256 times (once a pixel of a 16 x 16
# render) reads as never run, for this list and for the fuzzer's own feedback alike, and where
# threads share the counters the wrap comes and goes from run to run (their increments race).
# The targets and the seeds use odd pixel counts for that reason.
#
#   fuzz/coverage.sh TARGET [CORPUS=fuzz/kept-corpus/TARGET]
set -euo pipefail

target=${1:?usage: fuzz/coverage.sh TARGET [CORPUS]}
fuzz_dir=$(cd "$(dirname "$0")" && pwd)
root=$(dirname "$fuzz_dir")
corpus=${2:-$fuzz_dir/kept-corpus/$target}
binary=$fuzz_dir/target/x86_64-unknown-linux-gnu/release/$target
[[ -x $binary ]] || { echo "coverage: $binary is not built (cd fuzz && cargo +nightly fuzz build $target)" >&2; exit 2; }
[[ -d $corpus ]] || { echo "coverage: no corpus at $corpus" >&2; exit 2; }
source "$fuzz_dir/limits.sh"

log=$(mktemp "${TMPDIR:-/tmp}/coverage-$target.XXXXXX.log")
# A slow or crashing input is written beside the log, not into the current folder.
if ! "$binary" "${target_limits[@]}" -artifact_prefix="${log%.log}-" -runs=0 -print_coverage=1 "$corpus" > "$log" 2>&1; then
    echo "coverage: $target: the run failed (a crash in the corpus?): see $log" >&2
    exit 1
fi
inited=$(grep -m1 -o 'INITED cov: [0-9]*' "$log" | grep -o '[0-9]*$' || echo '?')
echo "coverage: $target: $(ls -A "$corpus" | wc -l) inputs from $corpus, $inited edges in all; log $log"
# COVERED_FUNC / UNCOVERED_FUNC: hits: H edges: C/T NAME... FILE:LINE
awk -v src="$root/src/" '
    /^(UN)?COVERED_FUNC: / && index($NF, src) == 1 {
        split($5, e, "/")
        covered += e[1]; total += e[2]; functions++
        if ($1 == "COVERED_FUNC:") { entered++; next }
        name = $6; for (i = 7; i < NF; i++) name = name " " $i
        never[++n] = sprintf("  %-44s %4d edges  %s", substr($NF, length(src) - 3), e[2], name)
    }
    END {
        printf "visphere src/: %d of %d functions entered, %d of their %d edges covered\n", entered, functions, covered, total
        printf "never entered (%d):\n", n
        for (i = 1; i <= n; i++) print never[i]
    }' "$log"
