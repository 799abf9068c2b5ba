// holistic_drive.js BASE_URL CLIPS_TXT OUT_DIR WWW_DIR — MediaPipe Holistic (CPU mode) on the e2e frames,
// each clip one tracked video (a fresh graph per clip), through tools/holistic_peer/page.html.
// Writes OUT_DIR/<clip>.txt, read by `e2e score` (tools/e2e/score.cpp): per frame
//   frame INDEX
//   pose N / pose_world N / left_hand N / right_hand N, each followed by N rows "x y z visibility"
//   (pose and hands: image px, z scaled like x; pose_world: metres, hip-centred; N = 0: not found;
//   left/right = the subject's own).
'use strict';
const puppeteer = require('puppeteer-core');
const fs = require('fs'), path = require('path');
const [BASE, CLIPS, OUT, WWW] = process.argv.slice(2);  // WWW: the served folder (frames in e2e/<clip>/)
const FPS = 30;

(async () => {
  fs.mkdirSync(OUT, {recursive: true});
  const clips = fs.readFileSync(CLIPS, 'utf8').split('\n').filter(Boolean).map(l => l.split(' ')[0]);
  const profile = fs.mkdtempSync(path.join(require('os').tmpdir(), 'mtc-e2e-holistic-'));
  const browser = await puppeteer.launch({
    executablePath: '/usr/bin/chromium', headless: true, protocolTimeout: 3600000,
    args: ['--headless', '--no-sandbox', '--no-first-run', '--disable-background-networking', '--disable-sync',
           '--disable-component-update', `--user-data-dir=${profile}`, '--enable-unsafe-swiftshader', '--use-angle=swiftshader']});
  const errors = [];
  const options = {modelComplexity: 1, smoothLandmarks: false, refineFaceLandmarks: false, enableSegmentation: false,
                   minDetectionConfidence: 0.5, minTrackingConfidence: 0.5, useCpuInference: true};
  try {
    for (const clip of clips) {
      const page = await browser.newPage();
      page.on('pageerror', e => errors.push(e.message));
      await page.goto(BASE + 'page.html', {waitUntil: 'load'});
      await page.evaluate(o => setup(o), options);
      const files = fs.readdirSync(path.join(WWW, 'e2e', clip)).filter(f => /^frame_\d+\.jpg$/.test(f)).sort();
      const rs = await page.evaluate((u, fps) => run(u, false, fps), files.map(f => `e2e/${clip}/${f}`), FPS);
      const f4 = v => (Math.round(v * 1e4) / 1e4).toString();
      let s = `# MediaPipe Holistic @mediapipe/holistic@0.5.1675471629, chromium headless, ${JSON.stringify(options)}\n`;
      rs.forEach((r, i) => {
        s += `frame ${parseInt(files[i].slice(6), 10)}\n`;
        for (const part of ['pose', 'pose_world', 'left_hand', 'right_hand']) {
          const lms = r[part];
          s += `${part} ${lms ? lms.length : 0}\n`;
          if (!lms) continue;
          for (const [x, y, z, v] of lms)
            s += part === 'pose_world' ? `${f4(x)} ${f4(y)} ${f4(z)} ${f4(v)}\n` : `${f4(x * r.w)} ${f4(y * r.h)} ${f4(z * r.w)} ${f4(v)}\n`;
        }
      });
      fs.writeFileSync(path.join(OUT, clip + '.txt'), s);
      const ms = rs.map(r => r.ms).sort((a, b) => a - b);
      console.log(`holistic ${clip}: ${rs.length} frames, pose found ${rs.filter(r => r.pose).length}, median ${ms[ms.length >> 1].toFixed(0)} ms`);
      await page.close();
    }
  } finally {
    await browser.close();
    fs.rmSync(profile, {recursive: true, force: true});
  }
  if (errors.length) { console.error('page errors:\n' + errors.join('\n')); process.exit(1); }
})().catch(e => { console.error('holistic_drive.js failed:', e && e.stack || e); process.exit(1); });
