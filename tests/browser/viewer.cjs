// Drives floe serve's page in headless Chromium (Debian's, through
// playwright-core): a non-blank canvas, stats that change, and the air
// temperature slider changing the heat the water gains from the air per
// simulated second. Usage: node viewer.cjs URL CHROMIUM
// Prints one JSON line of what it measured; exits 1 with a reason.
const { chromium } = require("playwright-core");

const [url, executablePath] = process.argv.slice(2);
const fail = (why) => { console.error(why); process.exit(1); };

(async () => {
  const browser = await chromium.launch({
    executablePath,
    headless: true,
    args: ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
      "--disable-component-update", "--no-first-run", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"],
  });
  try {
    const page = await browser.newPage({ viewport: { width: 900, height: 600 } });
    const errors = [];
    page.on("pageerror", (e) => errors.push(String(e)));
    await page.goto(url);
    await page.waitForFunction(() => window.floe && window.floe.frames >= 3, null, { timeout: 60000 });
    if (!(await page.evaluate(() => window.floe.glOk))) fail("no WebGL2 in the page");
    // Non-blank: pixels that are not the clear colour (0.9, 0.92, 0.95).
    const drawn = await page.evaluate(() => {
      const c = document.getElementById("canvas");
      const t = document.createElement("canvas");
      t.width = c.width; t.height = c.height;
      const x = t.getContext("2d");
      x.drawImage(c, 0, 0);
      const d = x.getImageData(0, 0, t.width, t.height).data;
      let n = 0;
      for (let i = 0; i < d.length; i += 4) {
        if (Math.abs(d[i] - 230) > 25 || Math.abs(d[i + 1] - 235) > 25 || Math.abs(d[i + 2] - 242) > 25) n++;
      }
      return n;
    });
    if (drawn < 500) fail(`the canvas is blank (${drawn} drawn pixels)`);
    const f0 = await page.evaluate(() => window.floe.stats.frame);
    await page.waitForFunction((f) => window.floe.stats.frame > f + 2, f0, { timeout: 60000 });
    const shown = await page.textContent("#s_frame");
    if (!(+shown > f0)) fail(`the stats panel shows frame ${shown}`);
    // Paused, stepped a fixed number of frames around the slider move.
    await page.click("#pause");
    await page.waitForTimeout(500);
    const rate = async () => {
      const s0 = await page.evaluate(() => window.floe.stats);
      await page.fill("#stepn", "3");
      await page.click("#step");
      await page.waitForFunction((f) => window.floe.stats.frame >= f + 3, s0.frame, { timeout: 60000 });
      const s1 = await page.evaluate(() => window.floe.stats);
      return (s1.air_energy_j - s0.air_energy_j) / (s1.time - s0.time);
    };
    const before = await rate();
    await page.$eval("#air", (el) => { el.value = "80"; el.dispatchEvent(new Event("change")); });
    await page.waitForFunction(() => window.floe.stats.controls.air_temperature === 80, null, { timeout: 30000 });
    const after = await rate();
    if (!(after > before + 1)) fail(`the air at 80 °C did not warm the water: ${before} then ${after} W`);
    if (errors.length) fail(`page errors: ${errors.join("; ")}`);
    console.log(JSON.stringify({ drawn, f0, before, after }));
  } finally {
    await browser.close();
  }
})().catch((e) => fail(String(e)));
