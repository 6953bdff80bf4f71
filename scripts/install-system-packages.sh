#!/usr/bin/env bash
# Debian packages for headless OpenGL: EGL through Mesa (llvmpipe), OSMesa as the fallback.
# Installs only what is missing; needs root (or sudo) the first time. Extra package names given as
# arguments are installed too (make test adds chromium, the headless browser of the report tests).
set -euo pipefail
pkgs=(libegl1 libegl-mesa0 libgbm1 libgl1-mesa-dri libopengl0 libgl1 libosmesa6 "$@")
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "system packages: all present (${pkgs[*]})"
  exit 0
fi
echo "system packages: installing ${missing[*]}"
sudo=""
if [ "$(id -u)" -ne 0 ]; then
  command -v sudo >/dev/null || { echo "error: need root or sudo to install ${missing[*]}" >&2; exit 1; }
  sudo="sudo"
fi
export DEBIAN_FRONTEND=noninteractive
$sudo apt-get update -qq
$sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"
