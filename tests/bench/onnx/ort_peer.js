#!/usr/bin/env node
// ort_peer.js -- ONNX Runtime (npm's onnxruntime-node, CPU execution
// provider) running the generator that tests/ref/export_onnx.py exported.
//
//   node ort_peer.js infer MODEL.onnx IN.json OUT.json [--threads N]
//       IN: {"B": b, "T": t, "D": d, "actor": [b*t*d], "x0": [b*d]} (flat,
//       standardized); OUT: {"reaction": [b*t*d], "attention": [b*t*t]}.
//       tests/integration/test_onnx_peer.py uses it.
//   node ort_peer.js bench MODEL.onnx [--threads N] [--seconds S] [--figures offline,batch]
//       One JSON line per figure in tests/bench/benchlib.py's format, with
//       "impl": "onnxruntime"; tests/bench/peer/bench_peer.py runs it.
//
// Sessions: intra-op threads N (the figure's thread count), one inter-op
// thread, sequential execution, every graph optimization; spinning off,
// because on a shared 2-core machine spinning threads lose to the other
// processes (the same reason the PyTorch peer sets OMP_WAIT_POLICY=PASSIVE).
'use strict';
const fs = require('fs');
const os = require('os');
const path = require('path');

let ort;
try {
    ort = require('onnxruntime-node');
} catch (e) {
    process.stderr.write(`ort_peer: onnxruntime-node not installed (npm ci --ignore-scripts in ${__dirname}): ${e.message}\n`);
    process.exit(2);
}

function die(msg) {
    process.stderr.write(`ort_peer: ${msg}\n`);
    process.exit(1);
}

function options(argv) {
    const o = { threads: 1, seconds: 1.5, figures: 'offline,batch' };
    for (let i = 0; i < argv.length; i++) {
        const k = argv[i], v = argv[i + 1];
        if (k === '--threads') { o.threads = parseInt(v, 10); i++; }
        else if (k === '--seconds') { o.seconds = parseFloat(v); i++; }
        else if (k === '--figures') { o.figures = v; i++; }
        else die(`unknown option ${k}`);
    }
    if (!(o.threads >= 1 && o.threads <= 64)) die('--threads must be 1..64');
    if (!(o.seconds > 0 && o.seconds <= 600)) die('--seconds must be in (0, 600]');
    return o;
}

async function session(model, threads) {
    return ort.InferenceSession.create(model, {
        executionProviders: ['cpu'],
        intraOpNumThreads: threads,
        interOpNumThreads: 1,
        executionMode: 'sequential',
        graphOptimizationLevel: 'all',
        extra: { session: { intra_op: { allow_spinning: '0' }, inter_op: { allow_spinning: '0' } } },
    });
}

// The graph's D and T from its input shape (T fixed, B symbolic).
function dims(sess) {
    const meta = sess.inputMetadata && sess.inputMetadata.find
        ? sess.inputMetadata.find((m) => m.name === 'actor') : null;
    if (meta && meta.shape && typeof meta.shape[1] === 'number' && typeof meta.shape[2] === 'number')
        return { T: meta.shape[1], D: meta.shape[2] };
    return null;
}

function feeds(B, T, D, actor, x0) {
    return {
        actor: new ort.Tensor('float32', actor, [B, T, D]),
        x0: new ort.Tensor('float32', x0, [B, D]),
    };
}

async function infer(model, inPath, outPath, o) {
    const req = JSON.parse(fs.readFileSync(inPath, 'utf8'));
    const { B, T, D } = req;
    if (!(B >= 1 && T >= 1 && D >= 1)) die('B, T and D must be >= 1');
    if (req.actor.length !== B * T * D || req.x0.length !== B * D) die('actor / x0: wrong length');
    const sess = await session(model, o.threads);
    const out = await sess.run(feeds(B, T, D, Float32Array.from(req.actor), Float32Array.from(req.x0)));
    fs.writeFileSync(outPath, JSON.stringify({
        reaction: Array.from(out.reaction.data), attention: Array.from(out.attention.data),
        reaction_dims: out.reaction.dims, attention_dims: out.attention.dims,
    }) + '\n');
}

function quantile(v, q) {
    const s = [...v].sort((a, b) => a - b);
    return s[Math.max(0, Math.min(s.length - 1, Math.ceil(q * s.length) - 1))];
}

function cpuModel() {
    const c = os.cpus();
    return c.length ? c[0].model.trim() : 'unknown';
}

function emit(figure, threads, kv) {
    const d = { impl: 'onnxruntime', figure, cpu: cpuModel(), cores: os.cpus().length, threads,
        load1: Math.round(os.loadavg()[0] * 100) / 100, onnxruntime: ort.env.versions
            ? ort.env.versions.common || ort.env.versions.node : undefined };
    Object.assign(d, kv);
    process.stdout.write(JSON.stringify(d) + '\n');
}

// Deterministic N(0, 1) inputs (Box-Muller over a 32-bit LCG): the cost does
// not depend on the values, as in the PyTorch peer.
function randn(n, seed) {
    const a = new Float32Array(n);
    let s = seed >>> 0;
    const u = () => { s = (Math.imul(s, 1664525) + 1013904223) >>> 0; return (s + 1) / 4294967297; };
    for (let i = 0; i < n; i++) a[i] = Math.sqrt(-2 * Math.log(u())) * Math.cos(2 * Math.PI * u());
    return a;
}

async function timed(sess, f, seconds, minRuns, warm) {
    for (let i = 0; i < warm; i++) await sess.run(f);
    const wall = [], cpu = [];
    const end = process.hrtime.bigint() + BigInt(Math.round(seconds * 1e9));
    while (wall.length < minRuns || process.hrtime.bigint() < end) {
        const c0 = process.cpuUsage(), t0 = process.hrtime.bigint();
        await sess.run(f);
        const t1 = process.hrtime.bigint(), c1 = process.cpuUsage(c0);
        wall.push(Number(t1 - t0) / 1e9);
        cpu.push((c1.user + c1.system) / 1e6);
    }
    return { wall, cpu };
}

async function bench(model, o) {
    const sess = await session(model, o.threads);
    const d = dims(sess);
    if (!d) die(`${model}: input "actor" has no fixed [B, T, D] shape`);
    const { T, D } = d;
    const figs = new Set(o.figures.split(','));
    if (figs.has('offline')) {
        const f = feeds(1, T, D, randn(T * D, 7), new Float32Array(D));
        const { wall, cpu } = await timed(sess, f, o.seconds, 30, 5);
        emit('offline', o.threads, { T, runs: wall.length, median_ms: quantile(wall, 0.5) * 1e3,
            p99_ms: quantile(wall, 0.99) * 1e3, cpu_median_ms: quantile(cpu, 0.5) * 1e3,
            unit: 'ms', note: 'Generator.forward exported by tests/ref/export_onnx.py (opset 13); process CPU time' });
    }
    if (figs.has('batch')) {
        for (const B of [1, 8, 32, 64, 128]) {
            const f = feeds(B, T, D, randn(B * T * D, 7), new Float32Array(B * D));
            const { wall } = await timed(sess, f, o.seconds, 3, 1);
            emit('batch_throughput', o.threads, { T, B, seq_per_s: B / quantile(wall, 0.5), unit: 'seq/s' });
        }
    }
}

async function main() {
    const [cmd, model, ...rest] = process.argv.slice(2);
    if (!cmd || !model) die('usage: ort_peer.js infer MODEL IN OUT [--threads N] | bench MODEL [--threads N] [--seconds S] [--figures F]');
    if (!fs.existsSync(model)) die(`${model}: no such file`);
    if (cmd === 'infer') {
        if (rest.length < 2) die('infer: MODEL IN.json OUT.json');
        await infer(path.resolve(model), rest[0], rest[1], options(rest.slice(2)));
    } else if (cmd === 'bench') {
        await bench(path.resolve(model), options(rest));
    } else {
        die(`unknown command ${cmd}`);
    }
}

main().catch((e) => die(e && e.message ? e.message : String(e)));
