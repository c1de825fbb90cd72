# Sourced by render.sh and render-take.sh: what both need, checked before any
# work, and the screenshot checked after it, each failure named on stderr.
needs() {
  command -v chromium >/dev/null 2>&1 || {
    echo "$0: chromium is not on PATH (Debian: apt install chromium)" >&2
    exit 1
  }
  [ -f "$here/node_modules/three/package.json" ] || {
    echo "$0: three.js is missing: npm ci --prefix tools/render" >&2
    exit 1
  }
}
# shot WORK OUT: copies the screenshot Chromium wrote to OUT, or fails.
shot() {
  [ -s "$1/shot.png" ] || {
    echo "$0: chromium wrote no screenshot (run it without >/dev/null to see why)" >&2
    exit 1
  }
  cp "$1/shot.png" "$2"
}
