#!/usr/bin/env bash
# Browser test of `pglqmix view` (docs/VIEW.md): makes a page from a small suite with CBS and
# independent-A* routes using the release binary, opens it in headless Chromium (the Debian
# `chromium` package, installed with apt when missing) driven by Playwright (npm
# `playwright-core`, which drives an installed browser and downloads none), and fails on any
# console error, page error or network request, or when the 3D view's screenshot is blank or
# lacks the UAVs' route colours. Prints "skipped: <why>" and exits 0 when Chromium or the npm
# packages cannot be installed. The screenshot is left in $BROWSER_CHECK_OUT (default
# target/browser_check/) for a person to look at.
set -euo pipefail
cd "$(dirname "$0")/.."
root="$(pwd)"
out="${BROWSER_CHECK_OUT:-$root/target/browser_check}"
PLAYWRIGHT_VERSION=1.66.0
PNGJS_VERSION=7.0.0

echo "== browser check of pglqmix view (scripts/browser_check.sh)"
skip() { echo "skipped: browser check: $*"; exit 0; }

chromium="${CHROMIUM:-/usr/bin/chromium}"
if [ ! -x "$chromium" ]; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    echo "browser check: installing Debian chromium with apt"
    { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends chromium; } \
      >/tmp/browser_check_apt.log 2>&1 || skip "chromium could not be installed with apt (see /tmp/browser_check_apt.log)"
  else
    skip "no $chromium, and no root apt-get to install Debian's chromium"
  fi
fi
[ -x "$chromium" ] || skip "no $chromium after installing"
command -v node >/dev/null && command -v npm >/dev/null || skip "node and npm are needed to drive chromium"

work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
(cd "$work" && echo '{"name":"browser-check","private":true}' > package.json \
  && npm install --no-audit --no-fund --silent "playwright-core@$PLAYWRIGHT_VERSION" "pngjs@$PNGJS_VERSION") \
  >"$work/npm.log" 2>&1 || { cat "$work/npm.log"; skip "npm could not install playwright-core and pngjs"; }

cargo build --release -q -p pglqmix
bin="$root/target/release/pglqmix"
"$bin" suite export --size 16 --seed 5 --count 3 --n-uavs 6 --out "$work/suite.json" >/dev/null
"$bin" plan --algo cbs --suite "$work/suite.json" --out "$work/cbs.json" >/dev/null
"$bin" plan --algo astar --suite "$work/suite.json" --out "$work/astar.json" >/dev/null
"$bin" view --suite "$work/suite.json" --trajectories "$work/cbs.json" "$work/astar.json" \
  --reference-paths --out "$work/view.html"
mkdir -p "$out"

cat > "$work/check.js" <<'EOF'
// Opens the page, exercises it, screenshots the 3D view and checks the pixels.
const fs = require('fs');
const path = require('path');
const { chromium } = require('playwright-core');
const { PNG } = require('pngjs');
const [page_path, shot_path, exe, profile] = process.argv.slice(2);
const problems = [];

(async () => {
  const context = await chromium.launchPersistentContext(profile, {
    executablePath: exe,
    headless: true,
    viewport: { width: 1200, height: 800 },
    args: [
      '--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
      '--disable-background-networking', '--disable-component-update', '--disable-sync',
      // WebGL without a GPU: ANGLE on SwiftShader, which Chromium only allows when asked.
      '--use-angle=swiftshader', '--enable-unsafe-swiftshader',
    ],
  });
  const page = context.pages()[0] || (await context.newPage());
  page.on('console', (m) => { if (m.type() === 'error') problems.push('console error: ' + m.text()); });
  page.on('pageerror', (e) => problems.push('page error: ' + e.message));
  const url = 'file://' + path.resolve(page_path);
  page.on('request', (r) => { if (r.url() !== url) problems.push('network request: ' + r.url()); });
  await page.goto(url);
  await page.waitForFunction(() => (window.pglViewFrames || 0) > 3, null, { timeout: 30000 });
  // Every instance and file once (building each scene), then a mid-episode frame of CBS.
  const info = await page.evaluate(() => {
    const v = window.pglView;
    for (let k = 0; k < v.data.instances.length; k++) {
      for (let f = 0; f < v.data.files.length; f++) { v.setInstance(k); v.setFile(f); }
    }
    v.setInstance(0);
    v.setFile(0);
    const run = v.data.instances[0].runs[0];
    v.setTime(run.steps / 2);
    return { instances: v.data.instances.length, files: v.data.files.length,
             uavs: run.paths.length, palette: v.data.palette };
  });
  const frames = await page.evaluate(() => window.pglViewFrames);
  await page.waitForFunction((n) => window.pglViewFrames > n + 3, frames);
  // The 3D view right of the panel (the panel's colour swatches must not count).
  const png = PNG.sync.read(await page.screenshot({ clip: { x: 350, y: 0, width: 850, height: 800 } }));
  await page.screenshot({ path: shot_path });
  await context.close();

  const px = png.width * png.height;
  const bg = [0xf4, 0xf5, 0xf7];
  let nonBg = 0;
  const distinct = new Set();
  const hits = new Array(info.uavs).fill(0);
  const rgb = info.palette.slice(0, info.uavs).map((h) => [1, 3, 5].map((i) => parseInt(h.slice(i, i + 2), 16)));
  const hue = (r, g, b) => {
    const mx = Math.max(r, g, b), mn = Math.min(r, g, b), d = mx - mn;
    if (d === 0) return [0, 0];
    let h = mx === r ? ((g - b) / d) % 6 : mx === g ? (b - r) / d + 2 : (r - g) / d + 4;
    return [(h * 60 + 360) % 360, d / mx];
  };
  const want = rgb.map(([r, g, b]) => hue(r, g, b));
  for (let i = 0; i < px; i++) {
    const r = png.data[4 * i], g = png.data[4 * i + 1], b = png.data[4 * i + 2];
    if (Math.abs(r - bg[0]) + Math.abs(g - bg[1]) + Math.abs(b - bg[2]) > 24) nonBg++;
    distinct.add((r >> 3) << 10 | (g >> 3) << 5 | (b >> 3));
    const [h, s] = hue(r, g, b);
    if (s < 0.45) continue;
    // A lit route pixel keeps its colour's hue; each pixel counts for the nearest UAV colour.
    let best = -1, bestD = 8;
    want.forEach(([wh, ws], u) => {
      const d = Math.min(Math.abs(h - wh), 360 - Math.abs(h - wh));
      if (ws > 0.45 && d < bestD) { best = u; bestD = d; }
    });
    if (best >= 0) hits[best]++;
  }
  const needed = 40;
  if (nonBg < 0.05 * px) problems.push(`blank view: only ${nonBg} of ${px} pixels differ from the background`);
  if (distinct.size < 50) problems.push(`flat view: ${distinct.size} distinct colours`);
  hits.forEach((n, u) => {
    if (n < needed) problems.push(`UAV ${u}'s colour ${info.palette[u]} covers ${n} pixels of the view (< ${needed})`);
  });
  console.log(`browser check: ${info.instances} instances x ${info.files} files rendered; view ${png.width}x${png.height}: ` +
    `${(100 * nonBg / px).toFixed(1)}% drawn, ${distinct.size} colours, route-colour pixels per UAV ${hits.join(' ')}`);
  if (problems.length) {
    for (const p of problems) console.log('FAIL ' + p);
    process.exit(1);
  }
})().catch((e) => { console.log('FAIL ' + e.stack); process.exit(1); });
EOF

NODE_PATH="$work/node_modules" node "$work/check.js" "$work/view.html" "$out/view.png" "$chromium" "$work/profile"
cp "$work/view.html" "$out/view.html"
echo "browser check passed: screenshot $out/view.png"
