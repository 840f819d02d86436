#!/usr/bin/env bash
# Opens a report's index.html in headless Chromium (no server: file://) and fails
# unless every image loaded, the page logged no console error and, when FIGURE names
# are given, the page as the browser loaded it has each of those figures (data-figure).
# Usage: tests/browser/check_report.sh REPORT_DIR [SCREENSHOT.png [FIGURE...]]
# Installs Debian's chromium when missing (CI runs as root).
set -euo pipefail
dir=${1:?usage: check_report.sh REPORT_DIR [SCREENSHOT.png [FIGURE...]]}
shot=${2:-$dir/screenshot.png}
index=$(cd "$dir" && pwd)/index.html
[[ -f $index ]] || { echo "FAIL: $index does not exist (run ins-health report first)" >&2; exit 1; }
if ! command -v chromium >/dev/null; then
  echo "installing chromium (Debian)"
  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null
fi
profile=$(mktemp -d)
trap 'rm -rf "$profile"' EXIT
flags=(--headless --no-sandbox --disable-gpu --disable-quic --no-first-run
  --disable-background-networking --disable-component-update --disable-sync
  --user-data-dir="$profile" --allow-file-access-from-files
  --enable-logging=stderr --v=0 --virtual-time-budget=10000)
log=$profile/console.log
dom=$(timeout 120 chromium "${flags[@]}" --dump-dom "file://$index" 2>"$log") || {
  echo "FAIL: chromium exited with an error" >&2; cat "$log" >&2; exit 1; }
title=$(grep -o '<title>[^<]*</title>' <<<"$dom" | head -1)
echo "page title: $title"
if [[ $title != *report-ok* ]]; then
  echo "FAIL: not every image loaded ($title)" >&2; exit 1
fi
for fig in "${@:3}"; do
  grep -q "data-figure=\"$fig\"" <<<"$dom" || { echo "FAIL: the page has no figure $fig" >&2; exit 1; }
done
if grep -E 'CONSOLE|Uncaught|SyntaxError' "$log" | grep -iE 'error|uncaught' >&2; then
  echo "FAIL: console errors on the page" >&2; exit 1
fi
timeout 120 chromium "${flags[@]}" --hide-scrollbars --window-size=1400,3000 \
  --screenshot="$shot" "file://$index" 2>>"$log" || {
  echo "FAIL: screenshot failed" >&2; tail -20 "$log" >&2; exit 1; }
[[ -s $shot ]] || { echo "FAIL: no screenshot written" >&2; exit 1; }
echo "ok: $title; screenshot $shot"
