#!/bin/sh
# Renders an animated glb of `kfm track` in headless Chromium with three.js
# (take.html: GLTFLoader + AnimationMixer) at the given times, one column each.
#   tools/render/render-take.sh OUT.png take.glb 0.5,3.2
# Needs `npm ci --prefix tools/render` (three.js) and chromium on PATH.
set -eu
here=$(cd "$(dirname "$0")" && pwd)
. "$here/needs.sh"
needs
out=$1; glb=$2; times=${3:-0.5,3}
work=$(mktemp -d "$here/.work.XXXXXX")
server=
trap '[ -n "$server" ] && kill "$server" 2>/dev/null; rm -rf "$work"' EXIT
cp "$glb" "$work/take.glb"
w=$(basename "$work")
n=$(echo "$times" | tr ',' '\n' | wc -l)
cell=${CELL:-360}
port=${PORT:-8766}
python3 -m http.server "$port" --bind 127.0.0.1 --directory "$here" >/dev/null 2>&1 &
server=$!
sleep 1
chromium --headless --no-sandbox --disable-gpu-sandbox --use-angle=swiftshader --enable-unsafe-swiftshader \
  --hide-scrollbars --window-size=$((cell * n)),$cell --virtual-time-budget=60000 \
  --screenshot="$work/shot.png" "http://127.0.0.1:$port/take.html?glb=$w/take.glb&t=$times&cell=$cell" >/dev/null 2>&1 ||
  { echo "$0: chromium failed (exit $?)" >&2; exit 1; }
shot "$work" "$out"
echo "$out"
