#!/bin/sh
# Renders glb files in headless Chromium with three.js (render.html): one row
# per glb (its fit report next to it, same stem, .json), columns at yaw 0°, 45°, 90°.
#   tools/render/render.sh OUT.png a.glb [b.glb ...]
# Needs `npm ci --prefix tools/render` (three.js) and chromium on PATH.
set -eu
here=$(cd "$(dirname "$0")" && pwd)
. "$here/needs.sh"
needs
out=$1; shift
work=$(mktemp -d "$here/.work.XXXXXX")
server=
trap '[ -n "$server" ] && kill "$server" 2>/dev/null; rm -rf "$work"' EXIT
query="yaws=${YAWS:-0,45,90}&pitch=${PITCH:-0}&cell=${CELL:-320}"
n=0
for glb in "$@"; do
  cp "$glb" "$work/$n.glb"
  cp "${glb%.glb}.json" "$work/$n.json"
  w=$(basename "$work")
  query="$query&glb=$w/$n.glb&report=$w/$n.json"
  n=$((n + 1))
done
port=${PORT:-8765}
python3 -m http.server "$port" --bind 127.0.0.1 --directory "$here" >/dev/null 2>&1 &
server=$!
sleep 1
cell=${CELL:-320}
chromium --headless --no-sandbox --disable-gpu-sandbox --use-angle=swiftshader --enable-unsafe-swiftshader \
  --hide-scrollbars --window-size=$((cell * 3)),$((cell * n)) --virtual-time-budget=60000 \
  --screenshot="$work/shot.png" "http://127.0.0.1:$port/render.html?$query" >/dev/null 2>&1 ||
  { echo "$0: chromium failed (exit $?)" >&2; exit 1; }
shot "$work" "$out"
echo "$out"
