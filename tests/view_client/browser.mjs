// Opens page.html in Debian's Chromium, headless, driven by Playwright (playwright-core: no
// browser download), pointed at a running `hitl-flow view`; waits until the page drew one
// camera frame, screenshots it, and reports {"event":"drawn",...} on stdout.
//
//   node browser.mjs ws://127.0.0.1:8765 OUT.png
import { mkdtempSync, rmSync } from "node:fs";
import { tmpdir } from "node:os";
import { join } from "node:path";
import { fileURLToPath, pathToFileURL } from "node:url";
import { chromium } from "playwright-core";

const [url, screenshot] = process.argv.slice(2);
const profile = mkdtempSync(join(tmpdir(), "hitl-view-chromium-"));
const say = (event, fields = {}) => console.log(JSON.stringify({ event, ...fields }));
const context = await chromium.launchPersistentContext(profile, {
  executablePath: process.env.CHROMIUM ?? "/usr/bin/chromium",
  headless: true,
  args: [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
  ],
  viewport: { width: 700, height: 580 },
});
try {
  const page = await context.newPage();
  page.on("console", (message) => say("console", { text: message.text() }));
  const file = pathToFileURL(join(fileURLToPath(new URL(".", import.meta.url)), "page.html"));
  await page.goto(`${file}?url=${encodeURIComponent(url)}`);
  say("opened", { page: file.href });
  await page.waitForFunction(() => window.drawn !== undefined || window.failed !== undefined, null, { timeout: 60000 });
  const drawn = await page.evaluate(() => window.drawn ?? { failed: window.failed });
  await page.screenshot({ path: screenshot });
  say("drawn", { ...drawn, screenshot });
} finally {
  await context.close();
  rmSync(profile, { recursive: true, force: true });
}
