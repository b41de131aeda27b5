#!/usr/bin/env bash
# Builds the browser viewer's page (make web-page) into OUT (default target/web/page): the
# library compiled to WebAssembly (crate web/, profile `web`) with its JS glue from
# wasm-bindgen, three.js from the npm registry (web/package-lock.json, pinned), and
# web/page/. Installs what it needs when missing: the wasm32-unknown-unknown target
# (rustup), wasm-bindgen-cli of the version web/Cargo.toml pins (cargo install, into
# target/web/tools), the npm packages (npm ci). Nothing is downloaded at page run time.
#
# With --if-possible (make test), a machine without rustup, node or npm gets a message and
# no page, and the browser test skips (it fails under CI).
set -euo pipefail
cd "$(dirname "$0")/.."
if_possible=0
if [ "${1:-}" = --if-possible ]; then
    if_possible=1
    shift
fi
out=${1:-target/web/page}
tools=target/web/tools

for p in rustup node npm; do
    if ! command -v "$p" > /dev/null; then
        echo "web-page: $p not found: install it (make system-packages installs Node.js as root) to build the viewer's page" >&2
        [ "$if_possible" = 1 ] && exit 0
        exit 1
    fi
done

if ! rustup target list --installed | grep -qx wasm32-unknown-unknown; then
    echo "web-page: adding the wasm32-unknown-unknown target" >&2
    rustup target add wasm32-unknown-unknown
fi
version=$(sed -n 's/^wasm-bindgen = "=\(.*\)"/\1/p' web/Cargo.toml)
if [ "$("$tools/bin/wasm-bindgen" --version 2> /dev/null)" != "wasm-bindgen $version" ]; then
    echo "web-page: installing wasm-bindgen-cli $version into $tools" >&2
    cargo install --quiet wasm-bindgen-cli --version "$version" --locked --root "$tools"
fi
if [ ! -f web/node_modules/.package-lock.json ] || [ web/package-lock.json -nt web/node_modules/.package-lock.json ]; then
    (cd web && npm ci --no-audit --no-fund --loglevel=error)
fi
cargo build --quiet -p find-web --target wasm32-unknown-unknown --profile web --locked

tmp=$(mktemp -d "${out%/}.tmp.XXXXXX")
trap 'rm -rf "$tmp"' EXIT
"$tools/bin/wasm-bindgen" --target web --no-typescript --out-dir "$tmp/pkg" \
    target/wasm32-unknown-unknown/web/find_web.wasm
cp web/page/index.html web/page/app.js web/page/worker.js "$tmp/"
three=web/node_modules/three
mkdir -p "$tmp/three/addons/controls"
cp "$three/build/three.module.js" "$three/build/three.core.js" "$three/LICENSE" "$tmp/three/"
cp "$three/examples/jsm/controls/OrbitControls.js" "$tmp/three/addons/controls/"
rm -rf "$out"
mkdir -p "$(dirname "$out")"
mv "$tmp" "$out"
trap - EXIT
echo "web-page: wrote $out ($(du -sh "$out" | cut -f1))" >&2
