# SPDX-License-Identifier: MIT OR Apache-2.0
#
# Sourced by saturate.sh and keep-corpus.sh with $target set: libFuzzer's limits for the target,
# in the array target_limits, and the sanitizers' options. The targets that decode pictures run
# with a 16 GiB malloc limit: the readers probe for a header's claimed size (src/memory.rs), a
# fallible reservation, which libFuzzer's default limit (its RSS limit, 2 GiB) reports as a
# crash (remap_maps reads LUT PNGs through the picture reader since 2026-12-24: its first run
# after that stopped at once on a PNG claiming 4,653,127 x 22 pixels). LeakSanitizer reads its
# suppressions from lsan.supp (allocations of threads that outlive an input). The text formats'
# targets get a dictionary (fuzz/dicts/): their keys and model names, which random mutation
# seldom spells (with the repository's own files as their only seeds, before fuzz/seeds/, the
# lens targets never reached six of the eight lens models).
limits_dir=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
case $target in
    picture | vector_map | remap_maps | sampling) target_limits=(-malloc_limit_mb=16384 -rss_limit_mb=8192) ;;
    *) target_limits=() ;;
esac
case $target in
    lens_file | view_file | detection_views | detection_lens) target_limits+=(-dict="$limits_dir/dicts/lens.dict") ;;
    calibration | marker_file) target_limits+=(-dict="$limits_dir/dicts/$target.dict") ;;
esac
export LSAN_OPTIONS="suppressions=$limits_dir/lsan.supp${LSAN_OPTIONS:+:$LSAN_OPTIONS}"
