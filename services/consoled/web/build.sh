#!/usr/bin/env bash
# Builds the console front end into OUT_DIR (services/consoled/CMakeLists.txt runs it): the
# page's own files from src/ and uPlot's distribution files from node_modules (installed by
# `npm ci` from package-lock.json in deploy/install_deps.sh). Nothing is fetched here.
# Usage: bash services/consoled/web/build.sh OUT_DIR
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
out="$1"
uplot="$here/node_modules/uplot/dist"
mkdir -p "$out"
tmp="$(mktemp -d "$out/.build.XXXXXX")"
trap 'rm -rf "$tmp"' EXIT
cp "$here/src/index.html" "$here/src/app.js" "$here/src/style.css" "$tmp/"
if [ -f "$uplot/uPlot.iife.min.js" ] && [ -f "$uplot/uPlot.min.css" ]; then
  cp "$uplot/uPlot.iife.min.js" "$uplot/uPlot.min.css" "$tmp/"
  cp "$here/node_modules/uplot/LICENSE" "$tmp/uPlot.LICENSE" 2>/dev/null || true
else
  echo "services/consoled/web/build.sh: uPlot is not installed in $here/node_modules;" \
       "run 'npm ci' there (deploy/install_deps.sh does) - the page will say so" >&2
  printf '%s\n' 'window.uPlot = undefined; /* npm ci was not run: see docs/console.md */' \
    > "$tmp/uPlot.iife.min.js"
  : > "$tmp/uPlot.min.css"
fi
for f in "$tmp"/*; do mv -f "$f" "$out/"; done
