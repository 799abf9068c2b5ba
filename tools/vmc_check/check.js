// tools/vmc_check/check.js — receives `mtc capture - --vmc 127.0.0.1:PORT` with an independent
// OSC implementation (npm `osc`, pinned by package-lock.json) and checks every message.
//   node check.js --mtc BIN --input FILE.y4m --models DIR [--frames N] [--unbundled]
//                 [--pace FPS] [--warmup S] [--timeout S] [-- extra mtc args]
// It spawns mtc with the Y4M on stdin (all at once, or one frame every 1/FPS s with --pace,
// to measure latency = receipt of frame i's bundle - the moment frame i was written to the
// pipe), decodes each datagram and checks per frame: /VMC/Ext/OK, /VMC/Ext/T, /VMC/Ext/Root/Pos,
// one /VMC/Ext/Bone/Pos per Unity HumanBodyBones bone that mtc drives (names from Unity's
// HumanBodyBones enum, transcribed below), unit quaternions (|q| within 1e-3 of 1), finite
// positions (the Hips 0.3-1.5 m above the floor, the shin hanging below the knee, the left
// upper arm at −X of its clavicle),
// /VMC/Ext/Blend/Val with the 52 ARKit names and values in [0, 1], then
// /VMC/Ext/Blend/Apply. Prints "RESULT ..." and exits 1 on any failure, 2 on timeout.
// Several people (extra args with --max-people N > 1; params.jsonl with person_id): which person
// each frame should carry is worked out here from params.jsonl's people lines by the rule of
// docs/people.md (--vmc-person ID: that id whenever present; otherwise the lowest id present,
// kept while out of sight up to 2 s of frames, then the lowest id present), and every received
// frame's T and Hips position must be that person's: frame / fps, and their world-frame pelvis
// R t + t_w (params.jsonl "world" and "t") in Unity axes (x negated), within 1 mm. RESULT then
// adds streamed=ID,ID... (the ids received, in turn) and hips_max_err_m.
// RESULT ends with bytes_sha1, the SHA-1 of every datagram received in order (each preceded by
// its length): equal for two runs that stream the same bytes.
"use strict";
const osc = require("osc");
const { spawn } = require("child_process");
const fs = require("fs");
const crypto = require("crypto");
const os = require("os");
const path = require("path");

const args = process.argv.slice(2);
const opt = { frames: 0, pace: 0, warmup: 4, timeout: 120, unbundled: false, extra: [] };
for (let i = 0; i < args.length; ++i) {
  const a = args[i];
  if (a === "--") { opt.extra = args.slice(i + 1); break; }
  if (a === "--unbundled") opt.unbundled = true;
  else opt[a.replace(/^--/, "")] = args[++i];
}
opt.frames = +opt.frames; opt.pace = +opt.pace; opt.timeout = +opt.timeout; opt.warmup = +opt.warmup;

// Unity HumanBodyBones (body + fingers; Jaw, eyes and the optional UpperChest-less variants
// are not sent by mtc). mtc sends all of these.
const SIDES = ["Left", "Right"];
const BODY = ["Hips", "Spine", "Chest", "UpperChest", "Neck", "Head"];
for (const s of SIDES)
  for (const b of ["UpperLeg", "LowerLeg", "Foot", "Toes", "Shoulder", "UpperArm", "LowerArm", "Hand"]) BODY.push(s + b);
for (const s of SIDES)
  for (const f of ["Thumb", "Index", "Middle", "Ring", "Little"])
    for (const p of ["Proximal", "Intermediate", "Distal"]) BODY.push(s + f + p);
const ARKIT = ["eyeBlinkLeft", "eyeLookDownLeft", "eyeLookInLeft", "eyeLookOutLeft", "eyeLookUpLeft", "eyeSquintLeft",
  "eyeWideLeft", "eyeBlinkRight", "eyeLookDownRight", "eyeLookInRight", "eyeLookOutRight", "eyeLookUpRight",
  "eyeSquintRight", "eyeWideRight", "jawForward", "jawLeft", "jawRight", "jawOpen", "mouthClose", "mouthFunnel",
  "mouthPucker", "mouthLeft", "mouthRight", "mouthSmileLeft", "mouthSmileRight", "mouthFrownLeft", "mouthFrownRight",
  "mouthDimpleLeft", "mouthDimpleRight", "mouthStretchLeft", "mouthStretchRight", "mouthRollLower", "mouthRollUpper",
  "mouthShrugLower", "mouthShrugUpper", "mouthPressLeft", "mouthPressRight", "mouthLowerDownLeft",
  "mouthLowerDownRight", "mouthUpperUpLeft", "mouthUpperUpRight", "browDownLeft", "browDownRight", "browInnerUp",
  "browOuterUpLeft", "browOuterUpRight", "cheekPuff", "cheekSquintLeft", "cheekSquintRight", "noseSneerLeft",
  "noseSneerRight", "tongueOut"];

const errors = [];
const fail = (m) => { if (errors.length < 20) errors.push(m); };
let frames = 0, bundles = 0, messages = 0, pending = null, maxNormErr = 0;
const received = [];  // per received frame: { t, hips: [x, y, z] }
const recvTimes = new Map();  // frame time T -> receipt (ms)

function checkFrame(msgs) {
  const addr = msgs.map((m) => m.address);
  const want0 = ["/VMC/Ext/OK", "/VMC/Ext/T", "/VMC/Ext/Root/Pos"];
  for (let i = 0; i < 3; ++i) if (addr[i] !== want0[i]) fail(`frame ${frames}: message ${i} is ${addr[i]}, expected ${want0[i]}`);
  if (addr[addr.length - 1] !== "/VMC/Ext/Blend/Apply") fail(`frame ${frames}: last message ${addr[addr.length - 1]}`);
  const bones = new Set(), blends = new Set();
  const rec = { t: NaN, hips: null };
  received.push(rec);
  for (const m of msgs) {
    const v = m.args.map((a) => a.value);
    if (m.address === "/VMC/Ext/T") rec.t = v[0];
    if (m.address === "/VMC/Ext/Bone/Pos" && v[0] === "Hips") rec.hips = v.slice(1, 4);
    if (m.address === "/VMC/Ext/Bone/Pos" || m.address === "/VMC/Ext/Root/Pos") {
      if (m.args.length !== 8 || m.args[0].type !== "s" || m.args.slice(1).some((a) => a.type !== "f"))
        { fail(`${m.address}: arguments ${m.args.map((a) => a.type).join("")}`); continue; }
      if (!v.slice(1).every(Number.isFinite)) fail(`${m.address} ${v[0]}: not finite`);
      const n = Math.hypot(v[4], v[5], v[6], v[7]);
      maxNormErr = Math.max(maxNormErr, Math.abs(n - 1));
      if (Math.abs(n - 1) > 1e-3) fail(`${m.address} ${v[0]}: |q| = ${n}`);
      if (m.address === "/VMC/Ext/Bone/Pos") {
        // the Hips in the world frame (Unity axes: Y up, the floor at 0): a standing pelvis height
        if (v[0] === "Hips" && !(v[2] > 0.3 && v[2] < 1.5)) fail(`frame ${frames}: Hips at height ${v[2]} m`);
        // a leg bone hangs below its parent (local position y < 0 in the T-pose rest)
        if (v[0] === "LeftLowerLeg" && !(v[2] < -0.2)) fail(`frame ${frames}: LeftLowerLeg offset y ${v[2]}`);
        // Unity is left-handed: an avatar facing +Z has its left at −X
        if (v[0] === "LeftUpperArm" && !(v[1] < -0.03)) fail(`frame ${frames}: LeftUpperArm offset x ${v[1]}`);
        if (!BODY.includes(v[0])) fail(`bone ${v[0]} is not a HumanBodyBones name`);
        if (bones.has(v[0])) fail(`bone ${v[0]} twice`);
        bones.add(v[0]);
      }
    } else if (m.address === "/VMC/Ext/Blend/Val") {
      if (!ARKIT.includes(v[0])) fail(`blendshape ${v[0]} is not an ARKit name`);
      if (!(v[1] >= 0 && v[1] <= 1)) fail(`blendshape ${v[0]} = ${v[1]} outside [0, 1]`);
      blends.add(v[0]);
    } else if (m.address === "/VMC/Ext/T") {
      recvTimes.set(Math.round(v[0] * 1000), Date.now());
    }
  }
  for (const b of BODY) if (!bones.has(b)) fail(`frame ${frames}: bone ${b} missing`);
  if (blends.size !== ARKIT.length) fail(`frame ${frames}: ${blends.size} blendshapes, expected ${ARKIT.length}`);
  ++frames;
}

const port = new osc.UDPPort({ localAddress: "127.0.0.1", localPort: 0, metadata: true });
const bytesHash = crypto.createHash("sha1");
port.on("raw", (data) => {
  const len = Buffer.alloc(4);
  len.writeUInt32BE(data.length);
  bytesHash.update(len);
  bytesHash.update(Buffer.from(data));
});
port.on("bundle", (b) => { ++bundles; messages += b.packets.length; checkFrame(b.packets); });
port.on("message", (m, timeTag, info) => {
  if (!opt.unbundled) return;  // inside bundles too: counted above
  ++messages;
  if (m.address === "/VMC/Ext/OK") pending = [];
  if (pending) pending.push(m);
  if (m.address === "/VMC/Ext/Blend/Apply" && pending) { checkFrame(pending); pending = null; }
});
port.on("error", (e) => fail("osc: " + e.message));

port.on("ready", () => {
  const udp = port.socket.address().port;
  const out = fs.mkdtempSync(path.join(os.tmpdir(), "vmc_check_"));
  const margs = ["capture", "-", "-o", out, "--quiet", "--models", opt.models, "--vmc", "127.0.0.1:" + udp,
    ...(opt.unbundled ? ["--vmc-unbundled"] : []), ...opt.extra];
  const mtc = spawn(opt.mtc, margs, { stdio: ["pipe", "inherit", "pipe"] });
  let stderr = "";
  mtc.stderr.on("data", (d) => { stderr += d; });
  const y4m = fs.readFileSync(opt.input);
  // split the Y4M into its header and frames (FRAME\n + W*H*3/2 bytes, 4:2:0)
  const hdrEnd = y4m.indexOf(10);
  const hdr = y4m.slice(0, hdrEnd + 1).toString();
  const W = +/ W(\d+)/.exec(hdr)[1], H = +/ H(\d+)/.exec(hdr)[1];
  const fr = /(^| )F(\d+):(\d+)/.exec(hdr);
  const fps = fr ? +fr[2] / +fr[3] : 30;
  const fsize = 6 + W * H * 3 / 2;
  let nin = Math.floor((y4m.length - hdrEnd - 1) / fsize);
  if (opt.frames > 0) nin = Math.min(nin, opt.frames);
  const sent = [];
  mtc.stdin.write(y4m.slice(0, hdrEnd + 1));
  let i = 0;
  const writeNext = () => {
    if (i >= nin) { mtc.stdin.end(); return; }
    sent.push(Date.now());
    mtc.stdin.write(y4m.slice(hdrEnd + 1 + i * fsize, hdrEnd + 1 + (i + 1) * fsize));
    ++i;
    // paced: after frame 0, WARMUP s for mtc's start-up (model loading), then 1/FPS s apart;
    // latency is reported for frames 1.. only
    if (opt.pace > 0) setTimeout(writeNext, i === 1 ? opt.warmup * 1000 : 1000 / opt.pace); else writeNext();
  };
  mtc.stdin.on("error", () => {});
  writeNext();
  const timer = setTimeout(() => {
    console.log(`RESULT vmc timeout after ${opt.timeout} s: ${frames} frames received`);
    mtc.kill("SIGTERM");
    process.exit(2);
  }, opt.timeout * 1000);
  mtc.on("exit", (code) => {
    setTimeout(() => {  // datagrams still in flight on loopback
      clearTimeout(timer);
      port.close();
      const params = fs.readFileSync(path.join(out, "params.jsonl"), "utf8").trim().split("\n").map((l) => JSON.parse(l));
      const several = params.some((p) => p.person_id !== undefined);
      let persons = params.filter((p) => p.person).length, streamed = [], hipsErr = 0;
      if (several) {  // the person each frame should carry (see the header)
        const vp = opt.extra.indexOf("--vmc-person");
        const want = vp >= 0 ? +opt.extra[vp + 1] : -1;
        const frameLines = params.filter((p) => p.people !== undefined);
        const expect = [];
        let cur = -1, last = -1;
        frameLines.forEach((fl, k) => {
          let id = -1;
          if (want >= 0) id = fl.people.includes(want) ? want : -1;
          else if (fl.people.includes(cur)) id = cur;
          else if (fl.people.length && (cur < 0 || k - last > 2 * fps)) id = cur = Math.min(...fl.people);
          if (id < 0) return;
          last = k;
          expect.push(params.find((p) => p.frame === fl.frame && p.person_id === id));
        });
        persons = expect.length;
        received.forEach((r, k) => {
          const p = expect[k];
          if (!p || !r.hips) return;
          if (Math.abs(r.t - p.frame / fps) > 1e-6) fail(`received frame ${k}: T ${r.t}, expected frame ${p.frame}'s`);
          const R = p.world.R, tw = p.world.t, t = p.t;
          const w = [0, 1, 2].map((a) => R[3 * a] * t[0] + R[3 * a + 1] * t[1] + R[3 * a + 2] * t[2] + tw[a]);
          const e = Math.hypot(r.hips[0] + w[0], r.hips[1] - w[1], r.hips[2] - w[2]);
          hipsErr = Math.max(hipsErr, e);
          if (e > 1e-3) fail(`received frame ${k} (frame ${p.frame}): Hips ${r.hips} are not person ${p.person_id}'s (${e.toFixed(3)} m off)`);
          if (streamed[streamed.length - 1] !== p.person_id) streamed.push(p.person_id);
        });
      }
      if (code !== 0) fail(`mtc exited ${code}: ${stderr.slice(-500)}`);
      if (frames !== persons) fail(`${frames} frames received, params.jsonl has ${persons} ${several ? "frames of the streamed person" : "frames with a person"}`);
      if (persons === 0) fail("no frame with a person");
      const lat = [];
      params.forEach((p, k) => {
        const r = recvTimes.get(Math.round(p.frame / fps * 1000));
        if (p.person && k > 0 && r !== undefined && sent[k] !== undefined) lat.push(r - sent[k]);
      });
      lat.sort((a, b) => a - b);
      const mean = lat.reduce((a, b) => a + b, 0) / Math.max(lat.length, 1);
      fs.rmSync(out, { recursive: true, force: true });
      console.log(`RESULT vmc frames_in=${nin} persons=${persons} frames_received=${frames} bundles=${bundles} ` +
        `messages=${messages} max_norm_err=${maxNormErr.toExponential(2)} ` +
        `latency_ms_mean=${mean.toFixed(1)} latency_ms_max=${(lat.length ? lat[lat.length - 1] : 0).toFixed(1)} ` +
        `pace_fps=${opt.pace}` + (several ? ` streamed=${streamed.join(",")} hips_max_err_m=${hipsErr.toExponential(2)}` : "") +
        ` errors=${errors.length} bytes_sha1=${bytesHash.digest("hex")}`);
      for (const e of errors) console.log("  " + e);
      process.exit(errors.length ? 1 : 0);
    }, 300);
  });
});
port.open();
