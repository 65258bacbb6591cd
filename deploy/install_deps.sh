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
  iproute2 openssl
)

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ "${#missing[@]}" -eq 0 ]; then
  echo "deploy/install_deps.sh: all ${#packages[@]} packages present"
  exit 0
fi

echo "deploy/install_deps.sh: installing ${missing[*]}"
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
