// Open the built book in headless Chromium and report what a reader would meet.
//
// Usage: node check_book.js BASE_URL [PAGE ...]
//   BASE_URL serves the built site (tests/test_browser.py starts a server on
//   127.0.0.1); each PAGE (notebooks/01_data.html, ...) is opened after the index,
//   the exercises and the glossary.  Prints one JSON object: the search results for "MRP", every
//   image that did not load, whether a folded solution opens when clicked,
//   and every console error and failed request, per page.
//
// The browser is @sparticuz/chromium (a Chromium build shipped inside the npm
// package) or, when CHROMIUM_PATH names one, a browser already installed.
"use strict";

const chromium = require("@sparticuz/chromium");
const puppeteer = require("puppeteer-core");

const PAGES = ["index.html", "docs/exercises.html", "docs/glossary.html",
  ...process.argv.slice(3)];

async function launch() {
  const executablePath = process.env.CHROMIUM_PATH || await chromium.executablePath();
  return puppeteer.launch({
    executablePath,
    headless: true,
    args: process.env.CHROMIUM_PATH ? ["--no-sandbox", "--disable-gpu"] : chromium.args,
  });
}

function watch(page, errors) {
  page.on("console", (msg) => {
    if (msg.type() === "error") errors.push(`console: ${msg.text()}`);
  });
  page.on("pageerror", (err) => errors.push(`page error: ${err.message}`));
  page.on("requestfailed", (req) =>
    errors.push(`request failed: ${req.url()} (${req.failure() && req.failure().errorText})`));
}

async function images(page) {
  // Wait for every image to settle (loaded or failed), scrolling lazy ones into view.
  await page.evaluate(async () => {
    const all = Array.from(document.images);
    for (const img of all) img.loading = "eager";
    await Promise.all(all.map((img) => img.complete ? null : new Promise((done) => {
      img.addEventListener("load", done, { once: true });
      img.addEventListener("error", done, { once: true });
    })));
  });
  return page.evaluate(() => Array.from(document.images).map((img) => ({
    src: img.getAttribute("src"), width: img.naturalWidth,
  })));
}

async function main() {
  const base = process.argv[2].replace(/\/?$/, "/");
  const browser = await launch();
  const report = { pages: {}, search: null, solution: null };
  try {
    for (const name of PAGES) {
      const page = await browser.newPage();
      const errors = [];
      watch(page, errors);
      await page.goto(base + name, { waitUntil: "networkidle0", timeout: 60000 });
      const imgs = await images(page);
      report.pages[name] = {
        images: imgs.length, broken: imgs.filter((i) => !(i.width > 0)).map((i) => i.src),
        errors,
      };
      if (name === "docs/exercises.html") {
        report.solution = await page.evaluate(async () => {
          const box = document.querySelector(".solution.dropdown");
          if (!box) return { found: false };
          const body = () => box.querySelector(".admonition-title ~ *");
          const shown = () => { const el = body(); return !!el && el.offsetParent !== null
            && el.getBoundingClientRect().height > 0; };
          const before = shown();
          const button = box.querySelector("button.toggle-button")
            || box.querySelector(".admonition-title");
          button.click();
          await new Promise((done) => setTimeout(done, 500));
          const after = shown();
          return { found: true, before, after, text: (body() || {}).innerText || "" };
        });
      }
      await page.close();
    }
    const page = await browser.newPage();
    const errors = [];
    watch(page, errors);
    await page.goto(base + "search.html?q=MRP", { waitUntil: "networkidle0", timeout: 60000 });
    await page.waitForFunction(() => {
      const status = document.querySelector("#search-results .search-summary, #search-results p");
      return status && !/preparing/i.test(status.textContent);
    }, { timeout: 30000 }).catch(() => null);
    const hits = await page.evaluate(() => Array.from(
      document.querySelectorAll("#search-results ul.search li a")).map((a) => a.getAttribute("href")));
    report.search = { hits, errors };
  } finally {
    await browser.close();
  }
  process.stdout.write(JSON.stringify(report) + "\n");
}

main().catch((err) => { process.stderr.write(`${err.stack || err}\n`); process.exit(2); });
