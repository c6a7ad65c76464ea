#!/usr/bin/env bash
# OpenSim-JAM's ForsimTool cases (genu validate jam): the default run into
# results/jam, the ignored tests (passive flexion, isometric extension),
# then the ablations
# that change one ingredient at a time (no muscle tone, no gravity, every
# frame after the start compared), each into its own folder beside it.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet --bin genu
bin="${CARGO_TARGET_DIR:-target}/release/genu"
"$bin" validate jam --out results/jam "$@"
cargo test -p genu-pipeline --release --test jam -- --ignored --nocapture
"$bin" validate jam --tone 0 --out results/jam_ablation_tone0 "$@"
"$bin" validate jam --no-gravity --out results/jam_ablation_no_gravity "$@"
"$bin" validate jam --max-rotation-speed 1000 --max-translation-speed 1000 \
    --out results/jam_all_frames "$@"
