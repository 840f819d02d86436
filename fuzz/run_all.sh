#!/usr/bin/env bash
# Runs every fuzz target for SECONDS each (default 15) on stable Rust (RUSTC_BOOTSTRAP=1
# lets cargo-fuzz pass its -Z flags; no sanitizer, as the code under test is safe Rust;
# -a: debug assertions and integer-overflow checks on, so an overflow is a crash),
# with -rss_limit_mb=512 and -timeout=5. Prints the executions per target; fails on any
# crash, leak of the limits or hang (the artifacts are in fuzz/artifacts/<target>/).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")"
SECONDS_PER_TARGET="${1:-15}"
export RUSTC_BOOTSTRAP=1
TARGETS=(cdr_decode bag_reader bag_stream params_yaml estimator estimator_coupled pipeline pipeline_coupled)
[ -d corpus/cdr_decode ] || bash ./seed_corpus.sh
# (a corpus seeded before bag_stream existed: it takes the bag reader's seeds)
[ -d corpus/bag_stream ] || { mkdir -p corpus/bag_stream && cp corpus/bag_reader/* corpus/bag_stream/; }
# (and before the coupled targets: the paper targets' seeds)
[ -d corpus/estimator_coupled ] || { mkdir -p corpus/estimator_coupled && cp corpus/estimator/* corpus/estimator_coupled/; }
[ -d corpus/pipeline_coupled ] || { mkdir -p corpus/pipeline_coupled && cp corpus/pipeline/* corpus/pipeline_coupled/; }
cargo fuzz build --sanitizer none -O -a
status=0
for t in "${TARGETS[@]}"; do
    mkdir -p "corpus/$t" "artifacts/$t" logs
    # Not in artifacts/: cargo-fuzz reports the newest file there as the failing input.
    log="logs/$t.log"
    if timeout $((SECONDS_PER_TARGET + 120)) cargo fuzz run --sanitizer none -O -a "$t" "corpus/$t" -- \
        -max_total_time="$SECONDS_PER_TARGET" -rss_limit_mb=512 -malloc_limit_mb=512 -timeout=5 \
        -print_final_stats=1 -seed="${FUZZ_SEED:-1}" >"$log" 2>&1; then
        result=ok
    else
        result=FAILED
        status=1
        tail -40 "$log"
    fi
    execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' | tail -1)
    printf 'fuzz %-17s %s executions: %s\n' "$t" "$result" "${execs:-?}"
done
exit "$status"
