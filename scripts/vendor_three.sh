#!/usr/bin/env bash
# Re-vendor three.js for the viewer from the npm registry (the files are committed, so users
# never need npm; run this only to upgrade). Usage: scripts/vendor_three.sh [VERSION]
set -euo pipefail
cd "$(dirname "$0")/.."
version=${1:-0.187.0}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
(cd "$tmp" && npm pack "three@$version" >/dev/null && tar xzf "three-$version.tgz")
dest=funart/viewer/static/vendor
mkdir -p "$dest"
cp "$tmp/package/build/three.module.js" "$tmp/package/build/three.core.js" \
   "$tmp/package/examples/jsm/controls/OrbitControls.js" "$tmp/package/examples/jsm/loaders/PLYLoader.js" "$dest/"
cp "$tmp/package/LICENSE" "$dest/LICENSE.three.txt"
echo "three@$version (npm), files: build/three.module.js build/three.core.js examples/jsm/controls/OrbitControls.js examples/jsm/loaders/PLYLoader.js" > "$dest/VERSION"
echo "vendored three@$version into $dest"
