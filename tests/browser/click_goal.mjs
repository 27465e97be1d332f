// Loads the page of `mmrl serve` in headless Chromium, clicks the ground at (x, z) and waits
// until the character stands there; prints one JSON line of what it measured.
//   node click_goal.mjs URL X Z [SCREENSHOT.png]
import { chromium } from "playwright-core";

const [url, gx, gz, screenshot] = process.argv.slice(2);
const goal = [Number(gx), Number(gz)];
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
  if (await attr("data-error")) await fail("page error: " + (await attr("data-error")));
  // A still camera, so that the point clicked is the point meant.
  await page.uncheck("#follow");
  await page.waitForTimeout(100);
  const [sx, sy] = await page.evaluate(([x, z]) => window.screenOf(x, z), goal);
  const root = async () => JSON.parse(await attr("data-root"));
  const distance = p => Math.hypot(p[0] - goal[0], p[1] - goal[1]);
  const before = distance(await root());
  const framesBefore = Number(await attr("data-frames-drawn"));
  const drawsBefore = Number(await attr("data-draws"));
  const clicked = Date.now();
  await page.mouse.click(sx, sy);
  let turned = null, reached = null;
  while (Date.now() - clicked < 40000) {
    const d = distance(await root());
    if (turned === null && d < before - 0.02) turned = Date.now() - clicked;
    if (Number(await attr("data-goals-reached")) >= 1 && d < 0.5) { reached = Date.now() - clicked; break; }
    await page.waitForTimeout(20);
  }
  const seconds = (Date.now() - clicked) / 1000;
  const frames = Number(await attr("data-frames-drawn")) - framesBefore;
  const draws = Number(await attr("data-draws")) - drawsBefore;
  if (screenshot) await page.screenshot({ path: screenshot });
  if (await attr("data-error")) await fail("page error: " + (await attr("data-error")));
  if (reached === null) await fail(`not at (${goal}) 40 s after the click; root ${JSON.stringify(await root())}`);
  console.log(JSON.stringify({
    click_to_moving_closer_ms: turned, reached_ms: reached,
    stream_frames_per_s: frames / seconds, draws_per_s: draws / seconds,
    click_pixel: [sx, sy], start_distance_m: before,
  }));
} finally {
  await browser.close();
}
