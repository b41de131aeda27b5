// Drives the viewer page in headless Chromium (puppeteer-core, Debian's chromium) the way a
// person does: waits for the model, drags sliders with the mouse, opens files through the
// page's file input, takes screenshots. Writes what the page shows to OUT/result.json for
// tests/web.rs to check against the command-line tools.
//
//   node web/test/browser.mjs URL OUT [--open F1,F2,..] [--fit F1,F2,..] [--bad F] [--drag-ms MS]
//
// --open, --fit and --bad each go through the page's file input as one choice of files;
// --fit is a fit folder's files with the scan it was fitted to.
import fs from 'node:fs';
import path from 'node:path';
import puppeteer from 'puppeteer-core';

const [url, out, ...rest] = process.argv.slice(2);
if (!url || !out) {
  console.error('usage: browser.mjs URL OUT [--open F1,F2,..] [--bad F] [--drag-ms MS]');
  process.exit(2);
}
const opt = (name) => {
  const i = rest.indexOf(name);
  return i >= 0 ? rest[i + 1] : undefined;
};
const open = opt('--open') ? opt('--open').split(',') : [];
const fit = opt('--fit') ? opt('--fit').split(',') : [];
const bad = opt('--bad');
const dragMs = Number(opt('--drag-ms') || 2000);
fs.mkdirSync(out, { recursive: true });

const browser = await puppeteer.launch({
  executablePath: process.env.CHROMIUM || '/usr/bin/chromium',
  headless: true,
  // WebGL without a GPU: SwiftShader, which Chromium enables only when asked. No sandbox:
  // CI runs as root, where Chromium refuses its sandbox.
  args: ['--no-sandbox', '--enable-unsafe-swiftshader', '--use-angle=swiftshader', '--window-size=1200,800'],
  defaultViewport: { width: 1200, height: 800 },
});
const result = { console: [], errors: [] };
let page = null;
let step = 'opening the page';
const pending = new Map();
try {
  page = await browser.newPage();
  // Generous: the test shares two cores with the rest of the suite.
  page.setDefaultTimeout(180000);
  page.on('console', (m) => result.console.push(`${m.type()}: ${m.text()}`));
  page.on('pageerror', (e) => result.errors.push(String(e)));
  // The requests under way, for a failure's report.
  page.on('request', (r) => pending.set(r, `${r.method()} ${r.url()} (${r.resourceType()})`));
  page.on('requestfinished', (r) => pending.delete(r));
  page.on('requestfailed', (r) => {
    pending.delete(r);
    result.console.push(`request failed: ${r.url()}: ${r.failure() && r.failure().errorText}`);
  });
  page.on('workercreated', (w) => result.workers = (result.workers || 0) + 1);
  const t0 = Date.now();
  await page.goto(url, { waitUntil: 'load' });
  step = 'waiting for the model';
  await page.waitForFunction(() => window.findView && window.findView.ready);
  result.load_ms = Date.now() - t0;
  result.status = await page.$eval('#status', (e) => e.textContent);
  result.message_at_load = await page.evaluate(() => window.findView.message);
  result.webgl = await page.evaluate(() => {
    const c = document.querySelector('#view canvas');
    const gl = c.getContext('webgl2') || c.getContext('webgl');
    const info = gl && gl.getExtension('WEBGL_debug_renderer_info');
    return info ? gl.getParameter(info.UNMASKED_RENDERER_WEBGL) : String(!!gl);
  });
  result.mean_positions = await page.evaluate(() => window.findView.positions());

  // A slider dragged with the mouse: pressed on its thumb (the middle, 0 σ), moved right
  // for about `ms` with a move every 8 ms (a 125 Hz mouse), released. The moves are sent
  // without waiting for the page, as a mouse does; the page coalesces them into one update
  // a frame. The rate is the page's updates between the first and the last of the drag.
  const cdp = await page.createCDPSession();
  const idle = () => page.waitForFunction(() => !window.findView.pending);
  const mouse = (type, x, y, buttons) =>
    cdp.send('Input.dispatchMouseEvent', { type, x, y, button: 'left', buttons, clickCount: type === 'mouseMoved' ? 0 : 1 });
  async function drag(id, fraction, ms) {
    const box = await (await page.$(`#${id}`)).boundingBox();
    const y = box.y + box.height / 2;
    const x0 = box.x + box.width / 2;
    const x1 = x0 + (fraction * box.width) / 2;
    await mouse('mouseMoved', x0, y, 0);
    await mouse('mousePressed', x0, y, 1);
    await idle();
    const before = await page.evaluate(() => window.findView.updates.length);
    const start = Date.now();
    const sent = [];
    await new Promise((done) => {
      const timer = setInterval(() => {
        const t = Math.min(1, (Date.now() - start) / ms);
        sent.push(mouse('mouseMoved', x0 + (x1 - x0) * t, y, 1));
        if (t >= 1) {
          clearInterval(timer);
          done();
        }
      }, 8);
    });
    await Promise.all(sent);
    await mouse('mouseReleased', x1, y, 0);
    await idle();
    const updates = await page.evaluate((b) => window.findView.updates.slice(b), before);
    const span = updates.length > 1 ? (updates[updates.length - 1].at - updates[0].at) / 1000 : NaN;
    return { id, moves: sent.length, updates: updates.length, per_second: (updates.length - 1) / span,
      update_ms: updates.map((u) => u.ms), eval_ms: updates.map((u) => u.eval_ms) };
  }
  step = 'dragging sliders';
  result.drags = [];
  result.drags.push(await drag('shape-0', 0.6, dragMs));
  result.drags.push(await drag('pose-1', -0.4, dragMs / 4));
  result.drags.push(await drag('texture-0', 0.5, dragMs / 4));
  await idle();
  result.state = await page.evaluate(() => ({
    sigmas: window.findView.sigmas,
    shown: window.findView.shown,
    codes: window.findView.codes(),
    positions: window.findView.positions(),
    colours: window.findView.colours(),
    workers: window.findView.workers.length,
  }));
  result.canvas = await page.$eval('#view canvas', (c) => {
    const r = c.getBoundingClientRect();
    return { x: r.x, y: r.y, width: r.width, height: r.height };
  });
  await page.screenshot({ path: path.join(out, 'model.png') });

  // One choice of files through the page's file input, read when the page says so.
  async function choose(files) {
    const before = await page.evaluate(() => window.findView.batches);
    await (await page.$('#open')).uploadFile(...files);
    await page.waitForFunction((n) => window.findView.batches > n, {}, before);
    return page.evaluate(() => ({
      files: window.findView.files,
      message: window.findView.message,
      shown: getComputedStyle(document.getElementById('message')).display,
      list: [...document.querySelectorAll('#files li')].map((li) => li.textContent),
      colourbar: getComputedStyle(document.getElementById('colourbar')).display,
      table: Object.fromEntries([...document.querySelectorAll('#measurements tr')].map((tr) =>
        [tr.dataset.key, tr.querySelector('.v').textContent])),
    }));
  }
  if (open.length) {
    step = 'opening files';
    result.opened = await choose(open);
    await page.screenshot({ path: path.join(out, 'files.png') });
  }
  if (bad) {
    step = 'opening a bad file';
    result.bad = await choose([bad]);
    await page.screenshot({ path: path.join(out, 'bad.png') });
  }
  if (fit.length) {
    step = 'opening a fit folder';
    result.fit = await choose(fit);
    result.fit.objects = await page.evaluate(() => window.findView.objects());
    await page.screenshot({ path: path.join(out, 'fit.png') });
  }
} catch (e) {
  result.errors.push(`driver, ${step}: ${e.stack || e}`);
  // Where the page was: its own words and a picture.
  if (page) {
    result.page_at_failure = await page.evaluate(() => ({
      status: document.getElementById('status').textContent,
      message: document.getElementById('message').textContent,
      state: window.findView && { ready: window.findView.ready, loading: window.findView.loading,
        pending: window.findView.pending,
        files: window.findView.files, updates: window.findView.updates.length },
    })).catch((err) => String(err));
    result.requests_under_way = [...pending.values()];
    await page.screenshot({ path: path.join(out, 'failure.png') }).catch(() => {});
  }
} finally {
  await browser.close();
  fs.writeFileSync(path.join(out, 'result.json'), JSON.stringify(result, null, 1));
}
process.exit(result.errors.length ? 1 : 0);
