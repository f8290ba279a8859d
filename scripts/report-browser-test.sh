#!/usr/bin/env bash
# reports/index.html as a reviewer's browser shows it: headless Chromium at
# 1280 px wide loads a copy of the report folder with a small measuring script appended to
# the page, and the page must have no horizontal scroll (scrollWidth ≤ clientWidth), no
# text under 11 px (computed font size of every element with text of its own) and every
# image loaded (complete, naturalWidth > 0). Writes a screenshot to
# target/report-1280.png. Chromium comes from apt (package `chromium`) when missing and
# running as root (scripts/chromium.sh); otherwise the check is skipped, loudly. `make test` runs it on the
# committed reports/ (the install takes about a minute once), `make test-report` alone.
set -euo pipefail
cd "$(dirname "$0")/.."
dir=$(cd "${1:-reports}" && pwd)
width=1280

name=report-browser-test
source scripts/chromium.sh

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cp -r "$dir" "$work/site"
cat > "$work/measure.js" <<'JS'
window.addEventListener('load', () => {
  const root = document.documentElement;
  const small = [];
  for (const el of document.body.querySelectorAll('*')) {
    const own = [...el.childNodes].some(n => n.nodeType === 3 && n.textContent.trim() !== '');
    if (!own || el.closest('details:not([open])') && el.tagName !== 'SUMMARY') continue;
    const px = parseFloat(getComputedStyle(el).fontSize);
    if (px < 11) small.push(el.tagName.toLowerCase() + ' ' + px + 'px: ' + el.textContent.trim().slice(0, 40));
  }
  const broken = [...document.images].filter(i => !(i.complete && i.naturalWidth > 0)).map(i => i.getAttribute('src'));
  const out = document.createElement('pre');
  out.id = 'exocal-measure';
  out.textContent = JSON.stringify({
    scrollWidth: root.scrollWidth, clientWidth: root.clientWidth,
    images: document.images.length, broken, small,
  });
  document.body.appendChild(out);
});
JS
page="$work/site/index.html"
sed -i 's#</body>#<script src="../measure.js"></script></body>#' "$page"
flags=(--headless --no-sandbox --disable-gpu --hide-scrollbars --allow-file-access-from-files --window-size=$width,1000 --virtual-time-budget=10000)
"$browser" "${flags[@]}" --dump-dom "file://$page" 2>/dev/null > "$work/dom.html"
mkdir -p target
"$browser" "${flags[@]}" --screenshot="$PWD/target/report-$width.png" "file://$dir/index.html" >/dev/null 2>&1 || true
json=$(sed -n 's#.*<pre id="exocal-measure">\(.*\)</pre>.*#\1#p' "$work/dom.html" | sed 's/&quot;/"/g; s/&lt;/</g; s/&gt;/>/g; s/&amp;/\&/g')
[ -n "$json" ] || { echo "report-browser-test: the measuring script did not run (no result in the DOM)" >&2; exit 1; }
echo "report-browser-test: $json"
python3 - "$json" "$width" <<'PY'
import json, sys
m = json.loads(sys.argv[1]); width = sys.argv[2]
problems = []
if m["scrollWidth"] > m["clientWidth"]:
    problems.append(f"horizontal scroll at {width} px: scrollWidth {m['scrollWidth']} > clientWidth {m['clientWidth']}")
if m["broken"]:
    problems.append(f"{len(m['broken'])} of {m['images']} images not loaded: {m['broken']}")
if m["small"]:
    problems.append(f"{len(m['small'])} elements with text under 11 px: {m['small'][:5]}")
if m["images"] == 0:
    problems.append("the page shows no image")
for p in problems:
    print("report-browser-test:", p)
print(f"report-browser-test: {'FAILED' if problems else 'ok'}: width {width} px, {m['images']} images loaded, no text under 11 px" if not problems else "report-browser-test: FAILED")
sys.exit(1 if problems else 0)
PY
