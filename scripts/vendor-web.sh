#!/usr/bin/env bash
# Refreshes the viewer's vendored front-end files from the npm registry: the versions pinned in
# viewer/web/package.json and package-lock.json (npm ci checks their integrity hashes), copied
# into viewer/web/vendor/ with their licence. The viewer embeds them; nothing is fetched at run
# time, and the page works with no network.
set -euo pipefail
cd "$(dirname "$0")/../viewer/web"
npm ci --ignore-scripts --no-audit --no-fund
three=node_modules/three
mkdir -p vendor/three
cp "$three/build/three.module.js" "$three/build/three.core.js" \
   "$three/examples/jsm/controls/OrbitControls.js" "$three/LICENSE" vendor/three/
rm -rf node_modules
echo "vendored three $(node -p "require('./package-lock.json').packages['node_modules/three'].version")"
