#!/usr/bin/env bash
# Render an armcal HTML report to a PNG with headless Chromium, so that a person can look at
# it. Installs Debian's `chromium` package if it is missing (needs root and apt).
#
#   scripts/render-report.sh [report.html] [report.png]
#
# Defaults: the demo's report, out/demo/report.html -> out/demo/report.png; the page is
# 1200 px wide and as tall as the report (estimated from its plots, table rows and
# paragraphs, with room to spare; HEIGHT=N overrides it), so the whole page is captured.
set -euo pipefail
html=${1:-out/demo/report.html}
png=${2:-${html%.html}.png}
if [ ! -f "$html" ]; then
  echo "render-report: no report at $html (run examples/demo.sh first)" >&2
  exit 2
fi
if ! command -v chromium >/dev/null 2>&1; then
  echo "render-report: installing chromium (Debian package)" >&2
  apt-get install -y chromium >/dev/null || { apt-get update >/dev/null && apt-get install -y chromium >/dev/null; }
fi
abs=$(cd "$(dirname "$html")" && pwd)/$(basename "$html")
if [ -z "${HEIGHT:-}" ]; then
  svgs=$(grep -o '<svg' "$html" | wc -l)
  rows=$(grep -o '<tr' "$html" | wc -l)
  paras=$(grep -o '<p[ >]\|<h[123]\|<li>' "$html" | wc -l)
  HEIGHT=$((600 + 380 * svgs + 30 * rows + 50 * paras))
fi
out=$(cd "$(dirname "$png")" && pwd)/$(basename "$png")
# a fresh profile, and no background connections (the machine's network is closed)
profile=$(mktemp -d)
trap 'rm -rf "$profile"' EXIT
chromium --headless --no-sandbox --disable-gpu --hide-scrollbars --disable-quic \
  --no-first-run --disable-background-networking --disable-component-update --disable-sync \
  --user-data-dir="$profile" \
  --screenshot="$out" --window-size=1200,"$HEIGHT" "file://$abs" 2>/dev/null
echo "render-report: $html -> $png"
