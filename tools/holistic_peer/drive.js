// drive.js BASE_URL OUT_DIR — runs MediaPipe Holistic in headless Debian chromium (puppeteer-core)
// in CPU mode (useCpuInference:true, TFLite XNNPACK in wasm) and writes text fixtures:
//   OUT_DIR/<stem>.txt    one per still (messi5, astronaut, grace_hopper), graph reset before each
//   OUT_DIR/franck_seq.txt  the first SEQ_N frames of franck.mp4 as one tracked sequence
// Fixture format (parsed by tests/test_measure.cpp), one block per frame:
//   frame NAME WIDTH HEIGHT SEND_MS [TRACKED_MS]   ms of holistic.send(); stills: SEND_MS from a
//                       fresh graph (reset), TRACKED_MS = median of 5 re-sends without reset
//   pose_detection SCORE X0 Y0 X1 Y1   (frames that ran the person detector) its score and its two
//                       alignment keypoints (hip centre, scale point), image px
//   pose_roi CX CY W H ROT   (frames with a pose) the body ROI the graph made from this frame's
//                       filtered alignment landmarks for the next frame: centre, size (px), rotation
//                       (radians, MediaPipe's sign)
//   <part> N            part in pose pose_world left_hand right_hand face; N = 0 when not found
//   x y z visibility    N lines; pose/hands/face x,y in image pixels (x right, y down, origin at
//                       the image's top-left corner: MediaPipe's normalised x*W, y*H), z as given
//                       (normalised, scaled like x); pose_world in metres; visibility -1 if absent
// left_hand / right_hand are the subject's own left / right (MediaPipe Holistic's convention).
'use strict';
const puppeteer = require('puppeteer-core');
const fs = require('fs'), path = require('path');
const BASE = process.argv[2], OUT = process.argv[3];
const STILLS = (process.env.STILLS || 'messi5.jpg astronaut.png grace_hopper.jpg noperson.png').split(/\s+/).filter(Boolean);
const SEQ_N = Number(process.env.SEQ_N || 100);
const VERSION_PIN = '0.5.1675471629';

// Protobuf fields of a message given as bytes: [[number, wire type, value]] (value: a number for
// varints, the bytes for length-delimited fields, a float for fixed32).
function pbFields(b) {
  const out = [];
  let i = 0;
  const varint = () => { let v = 0, m = 1, c; do { c = b[i++]; v += (c & 0x7f) * m; m *= 128; } while (c & 0x80); return v; };
  while (i < b.length) {
    const key = varint(), num = Math.floor(key / 8), wt = key & 7;
    if (wt === 0) out.push([num, wt, varint()]);
    else if (wt === 2) { const n = varint(); out.push([num, wt, b.slice(i, i + n)]); i += n; }
    else if (wt === 5) { out.push([num, wt, Buffer.from(b.slice(i, i + 4)).readFloatLE(0)]); i += 4; }
    else if (wt === 1) i += 8;
    else throw new Error('protobuf wire type ' + wt);
  }
  return out;
}
// mediapipe.NormalizedRect -> [x_center, y_center, width, height, rotation] (normalised, radians)
function rectOf(b) {
  const r = {};
  for (const [n, , v] of pbFields(b)) r[n] = v;
  return [r[1], r[2], r[4], r[3], r[5] || 0];
}
// mediapipe.Detection -> [score, keypoint 0 x, y, keypoint 1 x, y] (normalised)
function detectionOf(b) {
  let score = 0;
  const kps = [];
  for (const [n, wt, v] of pbFields(b)) {
    if (n === 3) score = wt === 5 ? v : Buffer.from(v).readFloatLE(0);  // repeated float score
    if (n === 4) for (const [m, , w] of pbFields(v)) if (m === 5) {    // location_data.relative_keypoints
      const k = {};
      for (const [q, , x] of pbFields(w)) k[q] = x;
      kps.push([k[1], k[2]]);
    }
  }
  return [score, kps[0][0], kps[0][1], kps[1][0], kps[1][1]];
}

function block(r, name) {
  const f = v => (Math.round(v * 1e4) / 1e4).toString();
  let s = `frame ${name} ${r.w} ${r.h} ${r.ms.toFixed(1)}${r.tracked_ms ? ' ' + r.tracked_ms.toFixed(1) : ''}\n`;
  if (r.pose_detection) {
    const [sc, x0, y0, x1, y1] = detectionOf(r.pose_detection);
    s += `pose_detection ${f(sc)} ${f(x0 * r.w)} ${f(y0 * r.h)} ${f(x1 * r.w)} ${f(y1 * r.h)}\n`;
  }
  if (r.pose_roi) {
    const [cx, cy, w, h, rot] = rectOf(r.pose_roi);
    s += `pose_roi ${f(cx * r.w)} ${f(cy * r.h)} ${f(w * r.w)} ${f(h * r.h)} ${(Math.round(rot * 1e6) / 1e6).toString()}\n`;
  }
  for (const part of ['pose', 'pose_world', 'left_hand', 'right_hand', 'face']) {
    const lms = r[part];
    s += `${part} ${lms ? lms.length : 0}\n`;
    if (!lms) continue;
    const world = part === 'pose_world';
    for (const [x, y, z, v] of lms)
      s += world ? `${f(x)} ${f(y)} ${f(z)} ${f(v)}\n` : `${f(x * r.w)} ${f(y * r.h)} ${f(z * r.w)} ${f(v)}\n`;
  }
  return s;
}

(async () => {
  fs.mkdirSync(OUT, {recursive: true});
  const profile = fs.mkdtempSync(path.join(require('os').tmpdir(), 'mtc-holistic-'));
  const browser = await puppeteer.launch({
    executablePath: '/usr/bin/chromium', headless: true, protocolTimeout: 1800000,
    args: ['--headless', '--no-sandbox', '--no-first-run', '--disable-background-networking', '--disable-sync',
           '--disable-component-update', `--user-data-dir=${profile}`, '--enable-unsafe-swiftshader', '--use-angle=swiftshader']});
  const errors = [];
  try {
    const open = async () => {
      const page = await browser.newPage();
      page.on('pageerror', e => errors.push(e.message));
      await page.goto(BASE + 'page.html', {waitUntil: 'load'});
      return page;
    };
    const common = {modelComplexity: 1, smoothLandmarks: false, refineFaceLandmarks: false, enableSegmentation: false,
                    minDetectionConfidence: 0.5, minTrackingConfidence: 0.5, useCpuInference: true};
    const header = o => `# MediaPipe Holistic @mediapipe/holistic@${VERSION_PIN} in ${'chromium'} headless, options ${JSON.stringify(o)}\n` +
                        `# produced by tools/holistic_peer/run.sh (drive.js); do not edit by hand\n`;
    let page = await open();
    const ver = await page.evaluate(o => setup(o), common);
    console.log('holistic version', ver);
    for (const name of STILLS) {
      const [r] = await page.evaluate((u) => run(u, true, 30), ['img/' + name]);
      // the first send after setup includes one-time work: time a second, identical still run
      const [r2] = await page.evaluate((u) => run(u, true, 30), ['img/' + name]);
      r.ms = r2.ms;
      // tracking mode on the same still (what consecutive video frames cost): 1 warm-up + 5 timed
      const rt = await page.evaluate((u) => run(u, false, 30), Array(6).fill('img/' + name));
      const tm = rt.slice(1).map(x => x.ms).sort((a, b) => a - b);
      r.tracked_ms = tm[2];
      fs.writeFileSync(path.join(OUT, name.replace(/\.[^.]+$/, '') + '.txt'), header(common) + block(r, name));
      console.log(name, 'ms', r.ms.toFixed(1), 'tracked ms', r.tracked_ms.toFixed(1), 'pose', !!r.pose, 'L', !!r.left_hand, 'R', !!r.right_hand, 'face', !!r.face);
    }
    if (SEQ_N > 0) {
      await page.close();
      page = await open();
      await page.evaluate(o => setup(o), common);
      const urls = Array.from({length: SEQ_N}, (_, i) => `franck/frame_${String(i + 1).padStart(4, '0')}.png`);
      const rs = await page.evaluate((u) => run(u, false, 25), urls);
      let s = header(common);
      rs.forEach((r, i) => { s += block(r, urls[i]); });
      fs.writeFileSync(path.join(OUT, 'franck_seq.txt'), s);
      const ms = rs.slice(1).map(r => r.ms).sort((a, b) => a - b);
      console.log('franck frames', rs.length, 'median ms (tracked)', ms[ms.length >> 1].toFixed(1),
                  'pose found', rs.filter(r => r.pose).length, 'face found', rs.filter(r => r.face).length);
    }
  } finally {
    await browser.close();
    fs.rmSync(profile, {recursive: true, force: true});
  }
  if (errors.length) { console.error('page errors:\n' + errors.join('\n')); process.exit(1); }
})().catch(e => { console.error('drive.js failed:', e && e.stack || e); process.exit(1); });
