// The headless Chromium both browser tests use: Debian's chromium (CHROMIUM, default
// /usr/bin/chromium) driven by playwright-core, WebGL on the CPU (SwiftShader) since the
// machines have no GPU. Playwright gives every launch a fresh, empty profile.

import { chromium } from 'playwright-core';

export const CHROMIUM = process.env.CHROMIUM || '/usr/bin/chromium';

export function launchChromium() {
  return chromium.launch({
    executablePath: CHROMIUM,
    headless: true,
    args: [
      '--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
      '--disable-background-networking', '--disable-component-update', '--disable-sync',
      '--use-angle=swiftshader', '--enable-unsafe-swiftshader',
    ],
  });
}

// Runs a test's `main`, printing `[name] FAILED at <step>: <message>` and exiting 1 on
// the first failure (`step()` names the step that was running).
export function runTest(name, main, step) {
  main().catch((e) => {
    const msg = e.message.startsWith(`${step()}:`) ? e.message : `${step()}: ${e.message}`;
    console.error(`[${name}] FAILED at ${msg}`);
    process.exit(1);
  });
}
