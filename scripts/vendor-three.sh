#!/usr/bin/env bash
# Reproduce the vendored three.js of the replay page (crates/view/assets/three/, see its
# VENDOR.md): npm packs the pinned three and esbuild, checks both against the integrity
# hashes below, and bundles the names that entry.js lists into three.bundle.min.js (an
# IIFE defining the global THREE, minified, licence comments kept). Needs Node.js and npm;
# building exocal does not (the bundle is committed). `--check`: rebuild into a temporary
# folder and fail if the committed bundle or LICENSE differ.
set -euo pipefail
cd "$(dirname "$0")/.."
THREE_VERSION=0.187.0
THREE_INTEGRITY=sha512-Qiu7R+Cmh8CstZsY1uJOSWnVlfo7ZtNLV7mF8Jltk3LB3AtDu9cRZlcnRKkAk8Y4z6KKw35z7Y7Urd7jWY8etA==
ESBUILD_VERSION=0.28.2
ESBUILD_INTEGRITY=sha512-HKVLS8dvII+xoKW9kmqxbRKrnWEXfJJr/FZhhJmiqIB0e053QNYFqOBouTMO/k5sID4MvCiUCvv8b9M4h32wIA==
ESBUILD_LINUX_X64_INTEGRITY=sha512-4xTZr1FUmSoQW4XIWmit3tzQrUTZM+N3P0XV8xROKYF50XfI7xeO90+1bZvNwxIufQ9hDQVRJH5YhgPVF8A/HQ==
assets=crates/view/assets/three
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

# npm pack prints the tarball's integrity; compare it with the pinned one.
pack() {
  local spec=$1 want=$2 got
  got=$(cd "$work" && npm pack --silent --json "$spec" | python3 -c 'import json,sys; print(json.load(sys.stdin)[0]["integrity"])')
  [ "$got" = "$want" ] || { echo "vendor-three: $spec: integrity $got, expected $want" >&2; exit 1; }
}
pack "three@$THREE_VERSION" "$THREE_INTEGRITY"
pack "esbuild@$ESBUILD_VERSION" "$ESBUILD_INTEGRITY"
pack "@esbuild/linux-x64@$ESBUILD_VERSION" "$ESBUILD_LINUX_X64_INTEGRITY"
mkdir -p "$work/node_modules/three" "$work/esbuild"
tar xzf "$work/three-$THREE_VERSION.tgz" -C "$work/node_modules/three" --strip-components=1
tar xzf "$work/esbuild-linux-x64-$ESBUILD_VERSION.tgz" -C "$work/esbuild" --strip-components=1
cp "$assets/entry.js" "$work/entry.js"
out="$work/out"
mkdir -p "$out"
"$work/esbuild/bin/esbuild" "$work/entry.js" --bundle --minify --format=iife --global-name=THREE \
  --legal-comments=inline --target=es2020 --log-level=warning --outfile="$out/three.bundle.min.js"
cp "$work/node_modules/three/LICENSE" "$out/LICENSE"
if grep -qi '</script' "$out/three.bundle.min.js"; then
  echo "vendor-three: the bundle contains '</script' and cannot be inlined" >&2
  exit 1
fi
if [ "${1:-}" = "--check" ]; then
  for f in three.bundle.min.js LICENSE; do
    cmp -s "$out/$f" "$assets/$f" || { echo "vendor-three: $assets/$f differs from a fresh build" >&2; exit 1; }
  done
  echo "vendor-three: ok: $assets matches three@$THREE_VERSION bundled by esbuild@$ESBUILD_VERSION"
else
  cp "$out/three.bundle.min.js" "$out/LICENSE" "$assets/"
  echo "vendor-three: wrote $assets/three.bundle.min.js ($(wc -c < "$assets/three.bundle.min.js") bytes) from three@$THREE_VERSION"
fi
