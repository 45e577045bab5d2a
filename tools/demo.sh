#!/usr/bin/env bash
# The demo (`make demo`): a simulated multi-camera observation of the paper's Orion set-up
# (three cameras with 400 mm nominal lenses on one mount, Beijing, 2016-12-07T15:09:29Z),
# calibrated and registered end to end with the embedded default catalogue (KStars stars.dat).
# Usage: tools/demo.sh [path/to/skyreg] [output dir]
set -euo pipefail
skyreg=${1:-build/skyreg}
out=${2:-out/demo}
mkdir -p "$out"

say() { printf '\n== %s\n' "$*"; }

say "The catalogue (KStars stars.dat, cached on first use)"
"$skyreg" catalog info

say "Where is Alnilam (HIP 26311) from Beijing at 2016-12-07T15:09:29Z? (the paper's pointing: az 146.3578, el 43.5525)"
"$skyreg" sky altaz --ra-deg 84.05338894 --dec-deg -1.20191914 --site 116.4075,39.904,50 \
  --time 2016-12-07T15:09:29Z

say "Simulate the paper's rig: true focal lengths differ from the 400 mm nominal; the mount reports its pointing with 0.05 deg error"
"$skyreg" simulate --scenario paper-orion --out "$out" --seed 1

status=0
# The simulated images are the ones with a truth file (a rerun also finds stack*.fits here).
for truth in "$out"/*.truth.json; do
  name=$(basename "$truth" .truth.json)
  fits="$out/$name.fits"
  say "Solve $name from the FITS header hints alone (nominal 400 mm lens, reported pointing)"
  if "$skyreg" solve "$fits" --json "$out/$name.solution.json"; then :; else status=$?; fi
done

say "Solve cam_a again BLIND: no site, time, pointing, focal length or pixel size (the first run builds and caches the pattern index)"
if "$skyreg" solve "$out/cam_a.fits" --blind --ignore-header --json "$out/cam_a.blind.json"; then :; else status=$?; fi

say "Register the cameras into one frame (the first camera's solution seeds the others; joint Ceres fit)"
if "$skyreg" register "$out/rig.json" --out "$out/registration"; then :; else status=$?; fi

say "Fuse the three images into cam_a's frame (Lanczos-3, flux-conserving, mean), with the registration just written"
if "$skyreg" stack "$out/rig.json" --registration "$out/registration/registration.json" \
    --out "$out/stack.fits"; then :; else status=$?; fi

say "Outputs are in $out: FITS, PNG previews, truth JSON (*.truth.json), solutions, registration/, stack.fits"
exit $status
