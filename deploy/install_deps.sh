#!/usr/bin/env bash
# Installs every Debian package the project needs to build, test and run.
# Idempotent: packages already present are skipped; safe to run on every CI job.
set -euo pipefail

packages=(
  cmake g++ clang pkg-config make git
  libhdf5-dev hdf5-tools libopencv-dev libeigen3-dev
  cyclonedds-dev cyclonedds-tools
  libsqlite3-dev sqlite3 catch2 libfec-dev
  libclang-rt-14-dev python3-h5py python3-numpy python3-matplotlib
  python3-scipy python3-skimage
  libtomlplusplus-dev nlohmann-json3-dev
  libnlopt-cxx-dev libnlopt-dev libopenmpi-dev openmpi-bin
  iproute2 openssl
  libcpp-httplib-dev chromium nodejs
)

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

# Debian's nodejs comes without npm; a nodejs that bundles npm (NodeSource) needs no package.
if ! command -v npm > /dev/null && ! printf '%s\n' "${missing[@]}" | grep -qx npm; then
  missing+=(npm)
fi

if [ "${#missing[@]}" -eq 0 ]; then
  echo "deploy/install_deps.sh: all ${#packages[@]} packages present"
else
  echo "deploy/install_deps.sh: installing ${missing[*]}"
  SUDO=""
  if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

# The console's front end and browser tests (services/consoled/web): uPlot and puppeteer-core
# from npm, exactly as package-lock.json pins them, installed into the tree (no browser download:
# the tests drive Debian's /usr/bin/chromium). Skipped when the lock file is the one installed.
web="$(cd "$(dirname "$0")/.." && pwd)/services/consoled/web"
if ! cmp -s "$web/package-lock.json" "$web/node_modules/.aosat-installed-lock.json"; then
  echo "deploy/install_deps.sh: npm ci in $web"
  (cd "$web" && PUPPETEER_SKIP_DOWNLOAD=1 npm ci --no-audit --no-fund --loglevel=error)
  cp "$web/package-lock.json" "$web/node_modules/.aosat-installed-lock.json"
fi
