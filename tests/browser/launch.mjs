// Headless Debian Chromium for the browser tests: software WebGL2 (SwiftShader) so the Rerun
// viewer renders without a GPU, no outside connections, a fresh profile removed on close.
import { mkdtempSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { chromium } from 'playwright-core';

/** A persistent context of Chromium at $CHROMIUM (default /usr/bin/chromium); `close()` ends
 * it and removes its profile. */
export async function launch(viewport) {
  const profile = mkdtempSync(join(tmpdir(), 'wismo-chromium-'));
  const context = await chromium.launchPersistentContext(profile, {
    executablePath: process.env.CHROMIUM ?? '/usr/bin/chromium',
    headless: true,
    viewport,
    args: [
      '--headless', '--no-sandbox', '--disable-gpu', '--use-angle=swiftshader',
      '--enable-unsafe-swiftshader', '--disable-background-networking',
      '--disable-component-update', '--disable-sync', '--no-first-run',
    ],
  });
  // Pages wait for the server's work (plans, replays) and the viewer draws in software: on a
  // loaded two-core machine a page can be busy well past Playwright's 30 s default, so every
  // wait of every page of this context may take 90 s unless it says otherwise. (A timeout
  // here is never what a test asserts.)
  context.setDefaultTimeout(90_000);
  const page = context.pages()[0] ?? (await context.newPage());
  return {
    context,
    page,
    async close() {
      await context.close();
      rmSync(profile, { recursive: true, force: true });
    },
  };
}
