#!/usr/bin/env bash
# OpenSim-JAM's cases (genu validate jam: the ForsimTool runs and COMAK's
# walk) on the reference's own model (models/lenhart2015_jam, its contact
# law and coordinate dampers): the default run into results/jam, the
# ignored tests (passive flexion, isometric extension), then the ablations
# that change one ingredient at a time, each into its own folder beside
# it: no muscle tone, no gravity, no coordinate dampers (genu's
# quasi-static equilibrium), the muscles as activation x F_max (no
# force-length-velocity or passive force), the model's Millard 2012 muscle
# curves instead of genu's own, OpenSim's wrap construction, every frame
# after the start
# compared; the
# walk with genu's cubic volume-weighted criterion, without reserves, and
# with COMAK's muscle forces prescribed; the contact law's formulation (nonlinear), layers (per
# mesh) and thickness (variable, to the back meshes of models/lenhart2015),
# each from an edited copy of the model file in results/jam_models; and the
# main job's model and law (models/lenhart2015).
set -euo pipefail
cd "$(dirname "$0")/.."
args=("$@") # the options for every run (inside ablate, "$@" is its own)
cargo build --release --quiet --bin genu
bin="${CARGO_TARGET_DIR:-target}/release/genu"
"$bin" validate jam --out results/jam "$@"
cargo test -p genu-pipeline --release --test jam -- --ignored --nocapture
"$bin" validate jam --tone 0 --out results/jam_ablation_tone0 "$@"
"$bin" validate jam --no-gravity --out results/jam_ablation_no_gravity "$@"
"$bin" validate jam --no-dampers --out results/jam_ablation_no_dampers "$@"
"$bin" validate jam --max-isometric --out results/jam_ablation_max_isometric "$@"
"$bin" validate jam --opensim-wrap --out results/jam_ablation_opensim_wrap "$@"
"$bin" validate jam --millard --out results/jam_millard "$@"
"$bin" validate jam --no-dampers --max-rotation-speed 1000 --max-translation-speed 1000 \
    --out results/jam_all_frames_no_dampers "$@"
for a in volume-weighted no-reserves reference-muscle-forces; do
    "$bin" validate jam --case walking_comak --$a --out "results/jam_ablation_${a//-/_}" "$@"
done
"$bin" validate jam --max-rotation-speed 1000 --max-translation-speed 1000 \
    --out results/jam_all_frames "$@"

# A copy of the reference's model file with one sed edit, its shared mesh
# paths made relative to the copy.
model=models/lenhart2015_jam/model.toml
ablate() {
    local name=$1 edit=$2 dir=results/jam_models/$1
    mkdir -p "$dir"
    sed -e 's|"\.\./lenhart2015/meshes/|"../../../models/lenhart2015/meshes/|' \
        -e "$edit" "$model" >"$dir/model.toml"
    if cmp -s "$model" "$dir/model.toml"; then
        echo "ablation $name: the edit changed nothing" >&2
        exit 1
    fi
    "$bin" validate jam --model "$dir" --out "results/jam_ablation_$name" "${args[@]}"
}
ablate nonlinear 's/^formulation = "linear"$/formulation = "nonlinear"/'
ablate per_mesh 's/^layers = "lumped"$/layers = "per_mesh"/'
femur_bone='back_mesh_file = "../../../models/lenhart2015/meshes/lenhart2015-R-femur-subchondral-bone.stl"'
ablate variable_thickness "s/^use_variable_thickness = false$/use_variable_thickness = true/
/^mesh_file = .*lenhart2015-R-femur-cartilage.stl\"$/a $femur_bone"
"$bin" validate jam --model models/lenhart2015 --out results/jam_main_job_model "$@"
