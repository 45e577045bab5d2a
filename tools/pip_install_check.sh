#!/usr/bin/env bash
# `pip install .` of the skyreg Python package into a fresh virtual environment, offline, with
# Debian's build tools (setuptools, wheel, python3-skbuild, cmake, pybind11-dev), then use it
# from outside the source tree (docs/python.md, "pip install").
#
# Usage: tools/pip_install_check.sh [WORK_DIR]   (default: a new temporary folder)
# Checks, each printed as it passes:
#   1. the package builds and installs (PEP 517: setuptools' backend, setup.py, scikit-build);
#   2. `cd / && python -c 'import skyreg'` imports the venv's copy, not the source or build tree;
#   3. skyreg.__version__ and the installed metadata (importlib.metadata) equal CMakeLists.txt's
#      project() version, read here with sed;
#   4. py.typed and the .pyi stubs are installed beside the modules;
#   5. a frame simulated by the skyreg program of the same build solves through the installed
#      package: its identified stars within 0.1 px (median) of the simulator's exact pixels and
#      the focal length within 0.5 % of the simulated one.
# Not part of ctest: a first build compiles the library in _skbuild/ (23 min on 2 loaded cores;
# ccache does not share objects with build/, whose folders are at another depth); later runs
# reuse _skbuild/ (seconds). SKYREG_PIP_FRESH=1 removes _skbuild/ first (a build from scratch).
# Needs: tools/install_deps.sh --package (python3-skbuild).
set -euo pipefail
repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
work=${1:-$(mktemp -d /tmp/skyreg-pip.XXXXXX)}
mkdir -p "$work"
venv="$work/venv"
rm -rf "$venv"
/usr/bin/python3 -m venv --system-site-packages "$venv"
unset PYTHONPATH
if [[ "${SKYREG_PIP_FRESH:-0}" == 1 ]]; then rm -rf "$repo/_skbuild"; fi
start=$(date +%s)
(cd "$repo" && CMAKE_BUILD_PARALLEL_LEVEL=${CMAKE_BUILD_PARALLEL_LEVEL:-2} \
   "$venv/bin/pip" install --no-build-isolation --no-index --no-deps -q .)
echo "1. pip install --no-build-isolation . : $(( $(date +%s) - start )) s"

want=$(sed -nE 's/^project\(skyreg VERSION ([0-9.]+).*/\1/p' "$repo/CMakeLists.txt")
exe="$repo/_skbuild/$("$venv/bin/python" -c 'import sysconfig, sys; print(f"{sysconfig.get_platform()}-{sys.version_info[0]}.{sys.version_info[1]}")')/cmake-build/skyreg"
"$exe" simulate --scenario small-test --out "$work/sim" >/dev/null
cd /
"$venv/bin/python" - "$venv" "$want" "$work/sim" <<'PY'
import importlib.metadata, json, math, os, sys
venv, want, sim = sys.argv[1:]
import skyreg
here = os.path.dirname(skyreg.__file__)
assert os.path.realpath(here).startswith(os.path.realpath(venv)), here
print(f"2. import skyreg from {os.getcwd()}: {here}")
meta = importlib.metadata.version("skyreg")
assert skyreg.__version__ == meta == want, (skyreg.__version__, meta, want)
print(f"3. skyreg.__version__ {skyreg.__version__} = metadata {meta} = CMakeLists.txt {want}")
stubs = sorted(n for n in os.listdir(here) if n.endswith(".pyi"))
assert os.path.isfile(os.path.join(here, "py.typed")) and "_skyreg.pyi" in stubs, stubs
print(f"4. py.typed and {len(stubs)} stubs: {' '.join(stubs)}")
r = skyreg.solve(os.path.join(sim, "small_e1.fits"))
truth = json.load(open(os.path.join(sim, "small_e1.truth.json")))
# Where the solved camera puts each identified star against where the simulator put it (its
# exact pixel), and the solved focal length against the simulated one.
true_uv = {s["id"]: (s["u_px"], s["v_px"]) for s in truth["stars"]}
s = r.stars
d = sorted(math.hypot(u - true_uv[i][0], v - true_uv[i][1])
           for i, u, v in zip(s.id, s.predicted_u_px, s.predicted_v_px) if i in true_uv)
median_px = d[len(d) // 2] if d else math.inf
focal_err = abs(r.camera.focal_mm / truth["camera"]["focal_mm"] - 1)
assert r.solved and len(d) > 100 and median_px < 0.1 and focal_err < 5e-3, (
    r.reason, len(d), median_px, focal_err)
print(f"5. solved small_e1.fits: {r.summary}; {len(d)} stars, median {median_px:.3f} px from "
      f"the simulator's pixels, focal {100 * focal_err:.3f} % off")
PY
echo "pip_install_check: all checks passed ($(( $(date +%s) - start )) s in all; work dir $work)"
