#!/usr/bin/env bash
# Installs the Debian packages skyreg needs, and only those that are missing.
# Idempotent: when everything is present it runs one dpkg-query and exits (well under a second).
# Usage: tools/install_deps.sh [--peers | --fuzz | --deep | --package | --stellarsolver]   (--peers adds the
# comparison tools used by benchmarks; --fuzz clang/libFuzzer for `make fuzz`; --deep the
# Stellarium catalogue; --package scikit-build for `pip install .`, tools/pip_install_check.sh)
set -euo pipefail

packages=(
  build-essential cmake pkg-config
  libeigen3-dev libceres-dev liberfa-dev libcfitsio-dev wcslib-dev libraw-dev
  libtiff-dev libpng-dev libjpeg-dev libnanoflann-dev libcli11-dev nlohmann-json3-dev
  libgtest-dev libgmock-dev libbenchmark-dev libcairo2-dev libxxhash-dev libcpp-httplib-dev
  libsqlite3-dev  # the deep-sky objects of KStars' OpenNGC.kscat (catalog/deep_sky.h)
  kstars-data
  python3 python3-astropy python3-numpy python3-sep
  chromium  # headless browser: the paper report's test checks that every image loads
  python3-astroquery python3-requests python3-pil  # ctest -R Serve: astroquery's own nova client; the annotated display's pixels
  pybind11-dev python3-dev python3-pytest python3-distributed python3-matplotlib
  libstellarsolver-dev  # ctest -R Dropin.StellarSolver: Debian's StellarSolver 2.4 (KStars' solver) runs its own code against the drop-ins and skyreg serve
)
if [[ "${1:-}" == "--peers" ]]; then
  packages+=(astrometry.net astrometry-data-tycho2 source-extractor)
fi
# --deep: Stellarium's star files (stars to V 10.5, ~0.6 million; a 246 MB download) for
# `--catalog /usr/share/stellarium/stars/default` (docs/catalog.md)
if [[ "${1:-}" == "--deep" ]]; then
  packages+=(stellarium-data)
fi
# --fuzz: clang with libFuzzer for `make fuzz`, Pillow for tools/make_fuzz_seeds.py (docs/fuzzing.md)
if [[ "${1:-}" == "--fuzz" ]]; then
  packages+=(clang libclang-rt-14-dev python3-pil)
fi

# --stellarsolver: accepted for older instructions; libstellarsolver-dev (the drop-in programs'
# harness, src/skyreg/dropin/stellarsolver_harness.cc; docs/dropin.md) is in the default set.
if [[ "${1:-}" == "--stellarsolver" ]]; then
  :
fi

# --package: scikit-build 0.16 for `pip install .` (setup.py; docs/python.md)
if [[ "${1:-}" == "--package" ]]; then
  packages+=(python3-skbuild)
fi

# One dpkg-query for all packages; a package dpkg has never heard of prints no line.
declare -A installed=()
while read -r name status; do
  [[ "$status" == "installed" ]] && installed["${name%%:*}"]=1
done < <(dpkg-query -W -f='${Package} ${db:Status-Status}\n' "${packages[@]}" 2>/dev/null || true)
missing=()
for p in "${packages[@]}"; do
  [[ -n "${installed[$p]-}" ]] || missing+=("$p")
done

if [[ ${#missing[@]} -eq 0 ]]; then
  exit 0
fi
echo "install_deps: installing ${missing[*]}" >&2
SUDO=""
if [[ $(id -u) -ne 0 ]]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
