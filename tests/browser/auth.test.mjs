// End-to-end test of the viewer against a server that needs an API key.
//
// BASE_URL=http://127.0.0.1:PORT API_KEY=sc_... node auth.test.mjs
//
// The server runs with `--api-keys` holding API_KEY. Checks that the page asks for a
// key as soon as the API answers 401 (the model info at load), that the open parts
// (page, sample list) work without one, that a wrong key is refused and asked for
// again, that the right key is kept in sessionStorage and sent as a bearer token (the
// model info shows, a completion runs), that a reload of the tab needs no new prompt,
// and that a new session asks again. Exits non-zero on the first failure.
//
// Environment: BASE_URL and API_KEY (required), CHROMIUM (default /usr/bin/chromium),
// COMPLETE_TIMEOUT_MS (default 180000).

import { launchChromium, runTest } from './chromium.mjs';

const BASE_URL = process.env.BASE_URL;
const API_KEY = process.env.API_KEY;
const COMPLETE_TIMEOUT_MS = Number(process.env.COMPLETE_TIMEOUT_MS || 180000);

if (!BASE_URL || !API_KEY) {
  console.error('BASE_URL and API_KEY must be set');
  process.exit(2);
}

let step = 'start';
const started = Date.now();
const log = (msg) => console.log(`[auth +${((Date.now() - started) / 1000).toFixed(1)}s] ${msg}`);
function check(cond, msg) {
  if (!cond) throw new Error(`${step}: ${msg}`);
}

async function main() {
  const browser = await launchChromium();
  const pageErrors = [];
  try {
    const context = await browser.newContext({ viewport: { width: 1280, height: 1000 } });
    const page = await context.newPage();
    page.on('pageerror', (e) => pageErrors.push(String(e)));
    // Every API request the page makes, with the Authorization it sent.
    const sent = [];
    page.on('request', (r) => {
      const path = new URL(r.url()).pathname;
      if (path.startsWith('/v1/models') || path.startsWith('/v1/complete')) sent.push({ path, auth: r.headers().authorization || null });
    });

    step = 'prompt on 401';
    const resp = await page.goto(`${BASE_URL}/`);
    check(resp && resp.status() === 200, `GET / answered ${resp && resp.status()} (the page must stay open)`);
    await page.waitForSelector('#auth:not([hidden])', { timeout: 60000 });
    check((await page.getAttribute('body', 'data-auth')) === 'needed', 'the key form is not in its "needed" state');
    check(/needs an API key/.test(await page.textContent('#auth-message')), `prompt reads "${await page.textContent('#auth-message')}"`);
    check(sent.length >= 1 && sent[0].auth === null, `the first API request carried ${JSON.stringify(sent[0])}`);
    // The sample list is open: it loads without a key.
    await page.waitForSelector('.sample[data-sample="chair"]', { timeout: 30000 });
    log('the page asked for a key; samples listed without one');

    step = 'wrong key';
    await page.fill('#api-key', 'sc_definitely-not-a-key');
    await page.click('#auth button[type="submit"]');
    await page.waitForSelector('body[data-auth="refused"]', { timeout: 30000 });
    check(await page.isVisible('#auth'), 'the key form closed after a refused key');
    check(/refused/.test(await page.textContent('#auth-message')), `refusal reads "${await page.textContent('#auth-message')}"`);
    check(sent.some((r) => r.auth === 'Bearer sc_definitely-not-a-key'), 'the wrong key was not sent as a bearer token');
    check((await page.evaluate(() => sessionStorage.getItem('shapecomplete.apiKey'))) === null, 'a refused key was kept');
    log('a wrong key is refused and asked for again');

    step = 'right key';
    await page.fill('#api-key', API_KEY);
    await page.click('#auth button[type="submit"]');
    await page.waitForSelector('#auth[hidden]', { state: 'attached', timeout: 30000 });
    await page.waitForFunction(() => document.querySelector('#model-info').textContent.includes('classes'), null, { timeout: 30000 });
    check((await page.evaluate(() => sessionStorage.getItem('shapecomplete.apiKey'))) === API_KEY, 'the key is not in sessionStorage');
    log(`model info: ${await page.textContent('#model-info')}`);

    step = 'complete with the key';
    await page.selectOption('#resolution', '32');
    await page.click('.sample[data-sample="chair"]');
    await page.waitForSelector('body[data-state="ready"]', { timeout: 30000 });
    await page.click('#complete');
    await page.waitForSelector('body[data-state="done"], body[data-state="error"]', { timeout: COMPLETE_TIMEOUT_MS });
    check((await page.getAttribute('body', 'data-state')) === 'done', `completion failed: ${await page.textContent('#error')}`);
    const completes = sent.filter((r) => r.path === '/v1/complete');
    check(completes.length >= 1 && completes.every((r) => r.auth === `Bearer ${API_KEY}`), `completion requests carried ${JSON.stringify(completes)}`);
    log('completed with the key');

    step = 'reload';
    sent.length = 0;
    await page.reload();
    await page.waitForFunction(() => document.querySelector('#model-info').textContent.includes('classes'), null, { timeout: 30000 });
    check(!(await page.isVisible('#auth')), 'the page asked again after a reload of the tab');
    check(sent.length >= 1 && sent.every((r) => r.auth === `Bearer ${API_KEY}`), `after a reload the page sent ${JSON.stringify(sent)}`);
    log('a reload keeps the key');

    step = 'new session';
    const other = await (await browser.newContext()).newPage();
    await other.goto(`${BASE_URL}/`);
    await other.waitForSelector('#auth:not([hidden])', { timeout: 60000 });
    log('a new session asks again');
    check(pageErrors.length === 0, `page errors: ${pageErrors.join('; ')}`);
    log('all checks passed');
  } finally {
    await browser.close();
  }
}

runTest('auth', main, () => step);
