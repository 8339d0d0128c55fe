#!/bin/sh
# Instructions per call of Controller::step (paper case 3, NE = 2, stage I
# and II) and of FlexArm::dynamics_into (M, h, c, NE = 2), counted by
# valgrind's callgrind over crates/control/examples/step_profile.rs: the
# difference between COUNT calls and 0 calls, over COUNT, so the set-up
# cancels. Builds only flexloop-control. `cargo bench --bench count` prints
# the same from the root package.
#
# Usage: benches/count.sh [COUNT]   (default 5000)
set -eu
count=${1:-5000}
cd "$(dirname "$0")/.."
cargo build --quiet --release -p flexloop-control --example step_profile
exe=${CARGO_TARGET_DIR:-target}/release/examples/step_profile
total() {
    valgrind --tool=callgrind --callgrind-out-file=/dev/null "$exe" "$1" "$2" 2>&1 >/dev/null |
        sed -n 's/.*Collected : *\([0-9]*\).*/\1/p'
}
for what in stage1 stage2 dynamics; do
    base=$(total "$what" 0)
    all=$(total "$what" "$count")
    echo "$what: $(( (all - base) / count )) instructions per call ($count calls)"
done
