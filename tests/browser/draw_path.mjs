// Loads the page of `mmrl serve` (a path task) in headless Chromium, draws a path on the ground
// with shift + drag through the ground points given, and waits until the character has
// followed it to its end; prints one JSON line of what the page and the API report.
//   node draw_path.mjs URL "x,z;x,z;..." [SCREENSHOT.png]
import { chromium } from "playwright-core";

const [url, pointsText, screenshot] = process.argv.slice(2);
const corners = pointsText.split(";").map(p => p.split(",").map(Number));
const browser = await chromium.launch({
  executablePath: process.env.CHROMIUM || "/usr/bin/chromium",
  args: ["--no-sandbox"],
});
const fail = async message => { console.error(message); await browser.close(); process.exit(1); };
try {
  const page = await browser.newPage({ viewport: { width: 960, height: 640 } });
  await page.goto(url);
  const attr = name => page.evaluate(n => document.documentElement.getAttribute(n), name);
  await page.waitForFunction(() => Number(document.documentElement.getAttribute("data-frames-drawn")) > 30, null, { timeout: 20000 });
  // A still camera, looking down on the path from high up, so that every point drawn is
  // the point meant.
  await page.uncheck("#follow");
  await page.mouse.move(480, 320);
  for (let k = 0; k < 2; k++) await page.mouse.wheel(0, 300);
  await page.waitForTimeout(200);
  // The drawn stroke: every corner, and points 25 cm apart between them.
  const ground = [];
  for (let k = 0; k + 1 < corners.length; k++) {
    const [a, b] = [corners[k], corners[k + 1]];
    const n = Math.max(1, Math.ceil(Math.hypot(b[0] - a[0], b[1] - a[1]) / 0.25));
    for (let i = 0; i < n; i++) ground.push([a[0] + (b[0] - a[0]) * i / n, a[1] + (b[1] - a[1]) * i / n]);
  }
  ground.push(corners[corners.length - 1]);
  const pixels = await page.evaluate(points => points.map(([x, z]) => window.screenOf(x, z)), ground);
  await page.keyboard.down("Shift");
  await page.mouse.move(pixels[0][0], pixels[0][1]);
  await page.mouse.down();
  for (const [x, y] of pixels.slice(1)) await page.mouse.move(x, y, { steps: 2 });
  await page.mouse.up();
  await page.keyboard.up("Shift");
  const drawn = Date.now();
  const state = () => page.evaluate(async () => (await fetch("/api/state")).json());
  let s = await state();
  while (Date.now() - drawn < 60000) {
    s = await state();
    if (s.path && s.path.version > 0 && !s.path.following) break;
    await page.waitForTimeout(100);
  }
  const sent = await page.evaluate(async () => (await fetch("/api/path")).json());
  if (screenshot) await page.screenshot({ path: screenshot });
  if (!s.path || s.path.version === 0) await fail("the drawn path never reached the server");
  if (s.path.following) await fail(`still following 60 s after drawing: ${JSON.stringify(s.path)}`);
  const end = sent.points[sent.points.length - 1];
  console.log(JSON.stringify({
    seconds: (Date.now() - drawn) / 1000,
    goals_reached: s.goals_reached,
    path_length_m: s.path.length_m,
    mean_deviation_m: s.path.mean_deviation_m,
    max_deviation_m: s.path.max_deviation_m,
    end_error_m: Math.hypot(end[0] - corners[corners.length - 1][0], end[1] - corners[corners.length - 1][1]),
    root: s.root,
  }));
} finally {
  await browser.close();
}
