// Opens a page of mmrl (the viewer `mmrl play` writes, as a file:// URL, or the page of
// `mmrl serve`) in headless Chromium, lets it run, measures its frame rate and screenshots
// it; prints one JSON line: the rate, whether shadows were on, the page pixel of the
// character's hips, the WebGL renderer and every request that left for another place.
//   node look.mjs URL SCREENSHOT.png [SECONDS] [WIDTHxHEIGHT]
import { chromium } from "playwright-core";

const [url, screenshot, secondsText, sizeText] = process.argv.slice(2);
const seconds = Number(secondsText || 4);
const [width, height] = (sizeText || "1280x720").split("x").map(Number);
const browser = await chromium.launch({
  executablePath: process.env.CHROMIUM || "/usr/bin/chromium",
  args: ["--no-sandbox"],
});
const fail = async message => { console.error(message); await browser.close(); process.exit(1); };
try {
  const page = await browser.newPage({ viewport: { width, height } });
  const home = new URL(url);
  const elsewhere = [];
  page.on("request", r => {
    const u = new URL(r.url());
    const same = home.protocol === "file:" ? u.href.split("#")[0] === home.href.split("#")[0] : u.origin === home.origin;
    if (!same && u.protocol !== "data:" && u.protocol !== "blob:") elsewhere.push(r.url());
  });
  const errors = [];
  page.on("pageerror", e => errors.push(String(e)));
  // A browser asks a server for /favicon.ico by itself; that 404 is no fault of the page.
  page.on("console", m => { if (m.type() === "error" && !m.location().url.endsWith("/favicon.ico")) errors.push(m.text()); });
  await page.goto(url);
  const attr = name => page.evaluate(n => document.documentElement.getAttribute(n), name);
  await page.waitForFunction(() => document.documentElement.getAttribute("data-status") === "ok"
    && Number(document.documentElement.getAttribute("data-frames-drawn")) > 10, null, { timeout: 30000 });
  await page.waitForTimeout(seconds * 1000);
  if (await attr("data-error")) await fail("page error: " + (await attr("data-error")));
  if (errors.length) await fail("console: " + errors.join("; "));
  const fps = Number(await attr("data-fps"));
  const shadows = (await attr("data-shadows")) === "true";
  const resolution = Number(await attr("data-resolution"));
  const renderer = await page.evaluate(() => {
    const gl = document.createElement("canvas").getContext("webgl2");
    const info = gl && gl.getExtension("WEBGL_debug_renderer_info");
    return info ? gl.getParameter(info.UNMASKED_RENDERER_WEBGL) : (gl ? gl.getParameter(gl.RENDERER) : "none");
  });
  const characterPixel = await page.evaluate(() => window.characterPixel());
  await page.screenshot({ path: screenshot });
  console.log(JSON.stringify({ fps, shadows, resolution, character_pixel: characterPixel, renderer, requests_elsewhere: elsewhere }));
} finally {
  await browser.close();
}
