#!/usr/bin/env node
// Time an exported glider policy (bench/x86/torch_policy.py --export) in ONNX Runtime.
//
//   node ort_policy.js MODEL.onnx IMG.u8 SCALE --threads T [--warmup W] [--runs N]
//                      [--logits OUT.json] [--shape H,W,C]
//
// IMG.u8 is the raw frame, H*W*C bytes in HWC order; the network's input is float32 NCHW
// [1, C, H, W] holding pixel * SCALE. H, W and C come from the model's input dimensions
// (or --shape when the model does not fix them). One JSON line goes to stdout; notes and
// errors go to stderr. Bad arguments or files exit with status 2.
//
// onnxruntime-node is loaded from $GLIDER_ORT_PREFIX/node_modules (an
// `npm install --prefix DIR` tree), else from the ordinary module path.
'use strict';

const fs = require('fs');
const path = require('path');

class UsageError extends Error {}

function loadOrt() {
  const prefix = process.env.GLIDER_ORT_PREFIX;
  if (prefix) {
    const where = path.join(prefix, 'node_modules', 'onnxruntime-node');
    try {
      return require(where);
    } catch (e) {
      process.stderr.write(`note: cannot load ${where} (${e.message.split('\n')[0]}); trying require('onnxruntime-node')\n`);
    }
  }
  try {
    return require('onnxruntime-node');
  } catch (e) {
    throw new UsageError('cannot load onnxruntime-node: set GLIDER_ORT_PREFIX to the directory given to ' +
                         '`npm install --prefix`, or install it on the module path');
  }
}

function parseArgs(argv) {
  const usage = 'usage: node ort_policy.js MODEL.onnx IMG.u8 SCALE --threads T [--warmup W] [--runs N] ' +
                '[--logits OUT.json] [--shape H,W,C]';
  const opts = {warmup: 20, runs: 200, threads: null, logits: null, shape: null};
  const pos = [];
  const intOpt = (name, v, min) => {
    if (v === undefined) throw new UsageError(`${name} needs a value\n${usage}`);
    if (!/^\d+$/.test(v) || Number(v) < min) throw new UsageError(`${name}: expected an integer >= ${min}, got '${v}'`);
    return Number(v);
  };
  for (let i = 0; i < argv.length; ++i) {
    const a = argv[i];
    if (a === '-h' || a === '--help') {
      process.stdout.write(usage + '\n');
      process.exit(0);
    } else if (a === '--threads') opts.threads = intOpt(a, argv[++i], 1);
    else if (a === '--warmup') opts.warmup = intOpt(a, argv[++i], 0);
    else if (a === '--runs') opts.runs = intOpt(a, argv[++i], 1);
    else if (a === '--logits') {
      opts.logits = argv[++i];
      if (opts.logits === undefined) throw new UsageError(`--logits needs a file\n${usage}`);
    } else if (a === '--shape') {
      const v = argv[++i];
      const m = /^(\d+),(\d+),(\d+)$/.exec(v || '');
      if (!m || [m[1], m[2], m[3]].some((d) => Number(d) < 1)) {
        throw new UsageError(`--shape: expected H,W,C (positive integers), got '${v}'`);
      }
      opts.shape = [Number(m[1]), Number(m[2]), Number(m[3])];
    } else if (a.startsWith('--')) throw new UsageError(`unknown option ${a}\n${usage}`);
    else pos.push(a);
  }
  if (pos.length !== 3) throw new UsageError(`expected MODEL.onnx IMG.u8 SCALE, got ${pos.length} positional argument(s)\n${usage}`);
  if (opts.threads === null) throw new UsageError(`--threads is required\n${usage}`);
  const scale = Number(pos[2]);
  if (!Number.isFinite(scale) || pos[2].trim() === '') throw new UsageError(`SCALE: expected a number, got '${pos[2]}'`);
  return {model: pos[0], image: pos[1], scale, ...opts};
}

// numpy's default ("linear") percentile of an ascending array.
function percentile(sorted, p) {
  const rank = (p / 100) * (sorted.length - 1);
  const lo = Math.floor(rank);
  const hi = Math.min(lo + 1, sorted.length - 1);
  return sorted[lo] + (sorted[hi] - sorted[lo]) * (rank - lo);
}

async function main() {
  const args = parseArgs(process.argv.slice(2));
  for (const [what, f] of [['model', args.model], ['image', args.image]]) {
    if (!fs.existsSync(f) || !fs.statSync(f).isFile()) throw new UsageError(`${f}: no such ${what} file`);
  }
  const ort = loadOrt();

  let session;
  try {
    session = await ort.InferenceSession.create(args.model, {
      intraOpNumThreads: args.threads,
      interOpNumThreads: 1,
      executionMode: 'sequential',
      graphOptimizationLevel: 'all',
    });
  } catch (e) {
    throw new UsageError(`${args.model}: ONNX Runtime cannot load it: ${e.message}`);
  }
  if (session.inputNames.length !== 1 || session.outputNames.length < 1) {
    throw new UsageError(`${args.model}: expected one input and an output, got inputs [${session.inputNames}] ` +
                         `outputs [${session.outputNames}]`);
  }
  const inputName = session.inputNames[0];
  const outputName = session.outputNames.includes('logits') ? 'logits' : session.outputNames[0];

  // [1, C, H, W] from the model when its dims are fixed numbers.
  let dims = null;
  const meta = (session.inputMetadata || [])[0];
  if (meta && meta.isTensor !== false && Array.isArray(meta.shape)) {
    if (meta.type && meta.type !== 'float32') {
      throw new UsageError(`${args.model}: input '${inputName}' is ${meta.type}, expected float32`);
    }
    if (meta.shape.length !== 4) {
      throw new UsageError(`${args.model}: input '${inputName}' has rank ${meta.shape.length}, expected [1, C, H, W]`);
    }
    if (meta.shape.every((d) => typeof d === 'number')) dims = meta.shape;
  }
  let h, w, c;
  if (args.shape) {
    [h, w, c] = args.shape;
    if (dims && (dims[0] !== 1 || dims[1] !== c || dims[2] !== h || dims[3] !== w)) {
      throw new UsageError(`--shape ${h},${w},${c} disagrees with the model's input [${dims}]`);
    }
  } else if (dims) {
    if (dims[0] !== 1) throw new UsageError(`${args.model}: input batch is ${dims[0]}, expected 1`);
    [c, h, w] = [dims[1], dims[2], dims[3]];
  } else {
    throw new UsageError(`${args.model}: the input's dimensions are not fixed; give --shape H,W,C`);
  }

  const raw = fs.readFileSync(args.image);
  if (raw.length !== h * w * c) {
    throw new UsageError(`${args.image}: ${raw.length} bytes, the model's image is ${h}x${w}x${c} (HWC) = ${h * w * c} bytes`);
  }
  // HWC u8 -> NCHW float32 * scale (the multiply in float32, as glider and torch_policy.py do).
  const scale = Math.fround(args.scale);
  const data = new Float32Array(c * h * w);
  for (let y = 0; y < h; ++y) {
    for (let x = 0; x < w; ++x) {
      for (let ch = 0; ch < c; ++ch) {
        data[(ch * h + y) * w + x] = Math.fround(raw[(y * w + x) * c + ch] * scale);
      }
    }
  }
  const feeds = {[inputName]: new ort.Tensor('float32', data, [1, c, h, w])};

  const first = await session.run(feeds);
  const logits = Array.from(first[outputName].data, Number);
  if (args.logits) fs.writeFileSync(args.logits, JSON.stringify({logits}) + '\n');

  for (let i = 0; i < args.warmup; ++i) await session.run(feeds);
  const ms = new Float64Array(args.runs);
  for (let i = 0; i < args.runs; ++i) {
    const t0 = process.hrtime.bigint();
    await session.run(feeds);
    ms[i] = Number(process.hrtime.bigint() - t0) / 1e6;
  }
  ms.sort();
  const versions = (ort.env && ort.env.versions) || {};
  process.stdout.write(JSON.stringify({
    runtime: 'onnxruntime',
    threads: args.threads,
    median_ms: percentile(ms, 50),
    p10_ms: percentile(ms, 10),
    p90_ms: percentile(ms, 90),
    min_ms: ms[0],
    runs: args.runs,
    ort_version: versions.node || versions.common || 'unknown',
  }) + '\n');
  if (session.release) await session.release();
}

main().catch((e) => {
  if (e instanceof UsageError) {
    process.stderr.write(`error: ${e.message}\n`);
    process.exit(2);
  }
  process.stderr.write(`error: ${e && e.stack ? e.stack : e}\n`);
  process.exit(1);
});
