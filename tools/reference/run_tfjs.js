// Runs one TFJS graph model with @tensorflow/tfjs@4.22.0 on the wasm backend (1 thread) on an
// input tensor written by `mtc nn-run --dump-input` (raw little-endian float32, NHWC, batch 1),
// and writes the outputs as a golden text file (format below). Used by make_goldens.sh.
//
// usage: node run_tfjs.js MODELS_DIR NET INPUT.f32 IMAGE_NAME OUT.txt [TENSOR,TENSOR,..]
//   TENSORs: write these graph tensors (named by tensor) instead of the signature outputs (a net
//   mtc converts up to its heads: MoveNet MultiPose). A model with an int32 input is fed the
//   input values as int32 (they must be integers: mtc rounds them, src/nn/preprocess.h).
//
// Golden format (one record per line, '#' lines are comments):
//   golden net=<net> image=<image> tfjs=<version> backend=<backend>
//   input shape=1,N,N,3 count=<n> sum=<float64 sum> sumsq=<float64 sum of squares>
//   output name=<signature name> shape=<dims> count=<n> sum=.. sumsq=.. min=.. max=.. mode=full|sampled
//   values <v0> <v1> ...                     (mode=full: every value, count <= 4096)
//   samples <k> <i0>:<v> <i1>:<v> ...       (mode=sampled: element i_j = floor(j * count / k))
//   toprows <r> <fields> <row>:<v>,<v>,... (rank-3 SSD heads [1,A,F]: the r rows with the largest
//                                            field 0 (the class logit), every field)
// Values are printed with 9 significant digits (float32 round-trips).
'use strict';
const fs = require('fs');
const path = require('path');
const tf = require('@tensorflow/tfjs');
const wasm = require('@tensorflow/tfjs-backend-wasm');

const FULL_MAX = 4096;
const SAMPLES = 1024;
const TOP_ROWS = 16;

const { localModel } = require('./tfjs_local_model');

const g9 = (v) => (Number.isFinite(v) ? Number(v.toPrecision(9)).toString() : String(v));

function stats(d) {
  let sum = 0, sumsq = 0, mn = Infinity, mx = -Infinity;
  for (let i = 0; i < d.length; i++) {
    const v = d[i];
    sum += v; sumsq += v * v;
    if (v < mn) mn = v;
    if (v > mx) mx = v;
  }
  return { sum, sumsq, mn, mx };
}

async function main() {
  const [modelsDir, net, inputPath, imageName, outPath, tensorList] = process.argv.slice(2);
  if (!outPath) {
    console.error('usage: node run_tfjs.js MODELS_DIR NET INPUT.f32 IMAGE_NAME OUT.txt');
    process.exit(2);
  }
  wasm.setWasmPaths(path.join(path.dirname(require.resolve('@tensorflow/tfjs-backend-wasm')), '/'));
  wasm.setThreadsCount(1);
  await tf.setBackend('wasm');
  await tf.ready();
  const jsonPath = path.join(modelsDir, net + '.json');
  const sig = JSON.parse(fs.readFileSync(jsonPath, 'utf8')).signature;
  const model = await tf.loadGraphModel(localModel(jsonPath));
  const inSpec = model.inputs[0];
  // unknown dims: batch 1, the others from the signature's input (MoveNet MultiPose: 256 x 256)
  const sigIn = sig && sig.inputs ? Object.values(sig.inputs)[0] : null;
  const sigDims = sigIn && sigIn.tensorShape ? sigIn.tensorShape.dim.map((d) => +d.size) : [];
  const shape = inSpec.shape.map((d, k) => (d > 0 ? d : k > 0 && sigDims[k] > 0 ? sigDims[k] : 1));
  const count = shape.reduce((a, b) => a * b, 1);
  const raw = fs.readFileSync(inputPath);
  if (raw.length !== count * 4) throw new Error(`${inputPath}: ${raw.length} bytes, expected ${count * 4} for ${shape}`);
  const input = new Float32Array(count);
  for (let i = 0; i < count; i++) input[i] = raw.readFloatLE(4 * i);
  let x;
  if (inSpec.dtype === 'int32') {
    const ints = Int32Array.from(input);
    for (let i = 0; i < count; i++) if (ints[i] !== input[i]) throw new Error(`${inputPath}: value ${input[i]} at ${i} is not an integer (int32 input)`);
    x = tf.tensor(ints, shape, 'int32');
  } else {
    x = tf.tensor(input, shape, 'float32');
  }

  // Signature outputs, sorted by signature name; requested by tensor name. Or the TENSORs given.
  const outs = tensorList
    ? tensorList.split(',').sort().map((t) => ({ key: t, tensor: t }))
    : Object.keys(sig.outputs).sort().map((key) => ({
      key: key.replace(/:0$/, ''),
      tensor: sig.outputs[key].name,
    }));
  const result = model.execute(x, outs.map((o) => o.tensor));
  const tensors = Array.isArray(result) ? result : [result];

  const lines = [];
  lines.push('# golden outputs of TensorFlow.js on the input tensor mtc nn-run dumped (see tools/reference/run_tfjs.js)');
  lines.push(`golden net=${net} image=${imageName} tfjs=${tf.version.tfjs} backend=${tf.getBackend()}`);
  const si = stats(input);
  lines.push(`input shape=${shape.join(',')} count=${count} sum=${si.sum.toPrecision(17)} sumsq=${si.sumsq.toPrecision(17)}`);
  for (let k = 0; k < outs.length; k++) {
    const t = tensors[k];
    const d = await t.data();
    const s = stats(d);
    const full = d.length <= FULL_MAX;
    lines.push(`output name=${outs[k].key} shape=${t.shape.join(',')} count=${d.length} sum=${s.sum.toPrecision(17)} ` +
      `sumsq=${s.sumsq.toPrecision(17)} min=${g9(s.mn)} max=${g9(s.mx)} mode=${full ? 'full' : 'sampled'}`);
    if (full) {
      lines.push('values ' + Array.from(d, g9).join(' '));
    } else {
      const parts = [];
      for (let j = 0; j < SAMPLES; j++) {
        const i = Math.floor((j * d.length) / SAMPLES);
        parts.push(`${i}:${g9(d[i])}`);
      }
      lines.push(`samples ${SAMPLES} ` + parts.join(' '));
      if (t.shape.length === 3) {
        const rows = t.shape[1], fields = t.shape[2];
        const idx = Array.from({ length: rows }, (_, r) => r).sort((a, b) => d[b * fields] - d[a * fields] || a - b);
        const top = idx.slice(0, TOP_ROWS).map((r) => `${r}:` + Array.from(d.slice(r * fields, (r + 1) * fields), g9).join(','));
        lines.push(`toprows ${TOP_ROWS} ${fields} ` + top.join(' '));
      }
    }
  }
  fs.writeFileSync(outPath, lines.join('\n') + '\n');
  tf.dispose(tensors);
  x.dispose();
  console.log(`${net} ${imageName}: ${outs.length} outputs -> ${outPath}`);
}

main().catch((e) => {
  console.error('run_tfjs.js FAILED:', e && e.stack ? e.stack : e);
  process.exit(1);
});
