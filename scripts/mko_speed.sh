#!/usr/bin/env bash
# Frames per second of MKO on the Lenhart walking trial (515 frames), genu
# and OpenSim 4.6 InverseKinematicsSolver (accuracy 1e-8, the same markers,
# weights and locked coordinates), measured in one run on this machine.
# Needs OpenSim 4.6 for Python (`pip install opensim numpy`).
set -euo pipefail
cd "$(dirname "$0")/.."
osim=$(cd scripts/opensim && python3 gen_ik.py --timing)
echo "$osim"
genu=$(cargo bench -q -p genu-mko --bench mko 2>/dev/null | grep -A3 "overground_17" | grep thrpt)
echo "genu MKO, overground_17: $genu"
o=$(echo "$osim" | sed -E 's/.*= ([0-9.]+) frames\/s.*/\1/')
# criterion: thrpt:  [low mid high] with units (elem/s or Kelem/s)
g=$(echo "$genu" | awk '{for(i=1;i<=NF;i++) if($i ~ /elem\/s/){n++; if(n==2){v=$(i-1); u=$i}} } END { if(u ~ /^K/) v*=1000; print v }')
echo "genu ${g} frames/s vs OpenSim ${o} frames/s: ratio $(awk -v g="$g" -v o="$o" 'BEGIN{printf "%.0f", g/o}')"
