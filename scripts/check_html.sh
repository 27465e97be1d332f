#!/usr/bin/env bash
# Loads a page written by `mmrl play` in headless Chromium and checks that it runs.
#
# Usage: check_html.sh PAGE.html SCREENSHOT.png [FRAGMENT]
# Fails (exit 1, one line saying why) when a script error is logged to the console or marked
# by the page (data-error on <html>), or when the page never drew (data-status="ok" and
# data-frames-drawn on <html>). Writes a 1280x720 screenshot for the caller to inspect.
# FRAGMENT (e.g. "t=12&follow=0&pause") picks the viewer's moment and camera.
# CHROMIUM overrides the browser (default /usr/bin/chromium).
set -euo pipefail
if [ $# -lt 2 ] || [ $# -gt 3 ]; then
  echo "usage: $0 PAGE.html SCREENSHOT.png [FRAGMENT]" >&2
  exit 2
fi
page=$(realpath "$1")
shot=$2
url="file://$page${3:+#$3}"
chromium=${CHROMIUM:-/usr/bin/chromium}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
run() {
  # A fresh profile each run; no network, no background services.
  local profile
  profile=$(mktemp -d -p "$work")
  "$chromium" --headless --no-sandbox --use-angle=swiftshader --enable-unsafe-swiftshader \
    --disable-quic --no-first-run \
    --disable-background-networking --disable-component-update --disable-sync \
    --user-data-dir="$profile" --window-size=1280,720 --hide-scrollbars \
    --virtual-time-budget=3000 --enable-logging=stderr --v=0 "$@" "$url"
}

run --dump-dom >"$work/dom.html" 2>"$work/dom.log" || {
  echo "check_html: chromium failed to load $page: $(tail -n 1 "$work/dom.log")"
  exit 1
}
if grep -E 'CONSOLE.*(Uncaught|Error)|:ERROR:CONSOLE' "$work/dom.log" >"$work/errors"; then
  echo "check_html: console error: $(head -n 1 "$work/errors")"
  exit 1
fi
html_tag=$(grep -o -m 1 '<html[^>]*>' "$work/dom.html" || true)
if [[ "$html_tag" == *data-error=* ]]; then
  echo "check_html: the page reports an error: $html_tag"
  exit 1
fi
if [[ "$html_tag" != *'data-status="ok"'* ]]; then
  echo "check_html: the page never finished starting: ${html_tag:-no <html> in the DOM}"
  exit 1
fi
drawn=$(sed -n 's/.*data-frames-drawn="\([0-9]*\)".*/\1/p' <<<"$html_tag")

run --screenshot="$shot" >"$work/shot.out" 2>"$work/shot.log" || {
  echo "check_html: chromium failed to take a screenshot: $(tail -n 1 "$work/shot.log")"
  exit 1
}
if [ ! -s "$shot" ]; then
  echo "check_html: no screenshot written to $shot"
  exit 1
fi
echo "check_html: ok: no script errors, ${drawn:-0} frames drawn, screenshot $shot"
