#!/usr/bin/python3
"""`make bench-peer`: the figures of tests/bench/bench.c for the PyTorch peer.

The peer is tests/ref/reactgan_ref.py (an independent implementation of the
same model), loaded from the same model file as the C benchmark, in float32
(the C build's precision).  One JSON line per figure, with "impl": "peer",
the CPU model, the torch thread count and the 1-minute load average.

  offline  one sequence, T = 40, Generator.forward under inference_mode,
           torch.set_num_threads(1); median and p99 ms
  stream   a step API written over the peer's own cells (LSTM.cell, the
           same attention and output as Generator.forward, plus D's forward
           LSTM as rg_stream_step runs it), 1 thread; us per frame
  batch    Generator.forward on B sequences at once, one thread and all cores
           as intra-op threads; sequences per second
  train    one D step (loss_d, RMSprop on D) and one G step (loss_g, RMSprop
           on G, reusing the D step's x̂ as the C trainer does) per batch of
           32, one thread and all cores; 4 batches, scaled to the epoch's window count
           (taken from `build/bench/bench --figures windows`)

With --onnx FILE (the same model exported by tests/ref/export_onnx.py; `make
bench-peer` makes it), ONNX Runtime's figures too, from
tests/bench/onnx/ort_peer.js (npm's onnxruntime-node, CPU), at 1 thread and
at all cores (up to 2), each right after the PyTorch figure of the same name:
  offline  one sequence, median and p99 ms ("impl": "onnxruntime")
  batch    B sequences per run, sequences per second
A missing node or onnxruntime-node gives one "skipped" line instead.
"""
import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import time

# On a shared machine OpenMP's spinning worker threads lose badly to other
# processes (measured: 2 threads ran 5-30x slower than 1); PASSIVE makes them
# sleep.  An explicit OMP_WAIT_POLICY in the environment wins.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import torch  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(os.path.dirname(HERE)))
sys.path.insert(0, os.path.join(REPO, "tests", "ref"))
sys.path.insert(0, os.path.dirname(HERE))
import reactgan_ref as R  # noqa: E402
import benchlib  # noqa: E402
from benchlib import CORES, quantile  # noqa: E402

T = 40


def load1():
    return os.getloadavg()[0]


def emit(figure, threads, load, **kv):
    benchlib.emit("peer", figure, threads, load, torch=torch.__version__,
                  omp_wait_policy=os.environ.get("OMP_WAIT_POLICY"), **kv)


def timed_loop(fn, seconds, min_runs, warm=5):
    for _ in range(warm):
        fn()
    wall, cpu = [], []
    end = time.perf_counter() + seconds
    while len(wall) < min_runs or time.perf_counter() < end:
        t0, c0 = time.perf_counter(), time.thread_time()
        fn()
        cpu.append(time.thread_time() - c0)
        wall.append(time.perf_counter() - t0)
    return wall, cpu


def actor(model, B, seed=7):
    g = torch.Generator().manual_seed(seed)
    return torch.randn(B, T, model.gen.D, generator=g, dtype=torch.float32)


def fig_offline(model, seconds):
    torch.set_num_threads(1)
    a = actor(model, 1)
    causal = model.attention == "causal"
    with torch.inference_mode():
        wall, cpu = timed_loop(lambda: model.gen(a, None, causal), seconds, 30)
    emit("offline", 1, load1(), T=T, runs=len(wall), median_ms=quantile(wall, .5) * 1e3,
         p99_ms=quantile(wall, .99) * 1e3, cpu_median_ms=quantile(cpu, .5) * 1e3, unit="ms",
         note="Generator.forward only (no canonical frame / standardization)")


class PeerStream:
    """One streaming session over the peer's modules: frame t in, x̂_t out."""

    def __init__(self, model):
        self.g, self.d = model.gen, model.disc
        self.hs, self.keys = [], []
        self.enc = [None] * len(self.g.enc)
        self.dec = None
        self.disc = None
        self.x = torch.zeros(1, self.g.D)
        self.x0 = self.x  # the start pose, for the anchored output layer

    def step(self, frame):  # frame [1, D], standardized
        g = self.g
        hs = []
        for k, (lstm, cols) in enumerate(zip(g.enc, g.cols)):
            h, c = self.enc[k] if self.enc[k] is not None else lstm.zero_state(1, frame)
            h, c = lstm.cell(frame[:, cols], h, c)
            self.enc[k] = (h, c)
            hs.append(h)
        h_t = torch.cat(hs, dim=1)
        self.hs.append(h_t)
        self.keys.append(h_t @ g.att_w_h.T)
        H = torch.stack(self.hs, dim=1)       # [1, t+1, E]
        K = torch.stack(self.keys, dim=1)     # [1, t+1, Ha]
        h, c = self.dec if self.dec is not None else g.dec.zero_state(1, frame)
        q = h @ g.att_w_d.T + g.att_b
        alpha = torch.softmax(torch.tanh(K + q[:, None, :]) @ g.att_v, dim=1)
        r = torch.einsum("bs,bse->be", alpha, H)
        h, c = g.dec.cell(torch.cat([self.x, r], dim=1), h, c)
        self.dec = (h, c)
        base = {"absolute": 0, "residual": self.x, "anchored": self.x0}[g.output]
        x = h @ g.out_weight.T + g.out_bias + base
        self.x = x
        hd, cd = self.disc if self.disc is not None else self.d.fwd.zero_state(1, x)
        self.disc = self.d.fwd.cell(x, hd, cd)
        return x


def fig_stream(model, seconds):
    torch.set_num_threads(1)
    a = actor(model, 1)
    frames = [a[:, t] for t in range(T)]

    def session():
        s = PeerStream(model)
        for f in frames:
            s.step(f)

    with torch.inference_mode():
        wall, cpu = timed_loop(session, seconds, 10, warm=3)
    emit("stream_step", 1, load1(), T=T, sessions=len(wall),
         us_per_frame_median=quantile(wall, .5) / T * 1e6,
         cpu_us_per_frame_median=quantile(cpu, .5) / T * 1e6, unit="us/frame")


def fig_batch(model, threads, seconds):
    torch.set_num_threads(threads)
    causal = model.attention == "causal"
    for B in (1, 8, 32, 64, 128):
        a = actor(model, B)
        with torch.inference_mode():
            model.gen(a, None, causal)
            rates = []
            end = time.perf_counter() + seconds
            while len(rates) < 3 or time.perf_counter() < end:
                t0 = time.perf_counter()
                model.gen(a, None, causal)
                rates.append(B / (time.perf_counter() - t0))
        emit("batch_throughput", threads, load1(), T=T, B=B, seq_per_s=quantile(rates, .5),
             unit="seq/s")


def fig_train(model, threads, windows, n_batches, seed=1):
    torch.set_num_threads(threads)
    B = 32
    g = torch.Generator().manual_seed(seed)
    opt_d = torch.optim.RMSprop(model.disc.parameters(), lr=0.01, alpha=0.9, eps=1e-7)
    opt_g = torch.optim.RMSprop(model.gen.parameters(), lr=0.01, alpha=0.9, eps=1e-7)
    times, cpu = [], []
    for i in range(n_batches + 1):  # batch 0 warms up
        a = torch.randn(B, T, model.gen.D, generator=g)
        b = torch.randn(B, T, model.gen.D, generator=g)
        y = torch.randint(0, model.n_classes, (B,), generator=g)
        t0, c0 = time.perf_counter(), time.process_time()
        x_hat = R.generate(model, a, b)[0]
        ld = R.loss_d(model, a, b, y, x_hat=x_hat)
        opt_d.zero_grad()
        ld.backward()
        opt_d.step()
        lg = R.loss_g(model, a, b, y, x_hat=x_hat)
        opt_g.zero_grad()
        lg.backward()
        opt_g.step()
        if i:
            times.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
    med = quantile(times, .5)
    per_epoch = math.ceil(windows / B)
    emit("train_epoch", threads, load1(), windows=windows, batch=B, batches_timed=n_batches,
         batch_median_s=med, s_per_epoch=med * per_epoch,
         cpu_core_s_per_epoch=quantile(cpu, .5) * per_epoch, unit="s/epoch",
         note="random standardized windows of the hh shape; loss_d + loss_g, RMSprop")


ORT_PEER = os.path.join(REPO, "tests", "bench", "onnx", "ort_peer.js")


def fig_onnx(onnx, figure, threads, seconds):
    """ONNX Runtime's lines for one figure, relayed as they come."""
    if not onnx:
        return
    node = shutil.which("node")
    if not node:
        benchlib.emit("onnxruntime", figure, threads, load1(), skipped="node not installed")
        return
    cmd = [node, ORT_PEER, "bench", onnx, "--threads", str(threads), "--seconds", str(seconds),
           "--figures", figure]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    except (OSError, subprocess.TimeoutExpired) as e:
        benchlib.emit("onnxruntime", figure, threads, load1(), skipped=f"ort_peer.js: {e}")
        return
    if proc.returncode != 0:
        why = (proc.stderr.strip().splitlines() or [f"rc {proc.returncode}"])[-1]
        benchlib.emit("onnxruntime", figure, threads, load1(), skipped=why)
        return
    sys.stdout.write(proc.stdout)
    sys.stdout.flush()


def count_windows(data):
    exe = os.path.join(REPO, "build", "bench", "bench")
    try:
        out = subprocess.run([exe, "--figures", "windows", "--data", data], capture_output=True,
                             text=True, timeout=60).stdout
        n = json.loads(out.strip().splitlines()[-1])["windows"]
        return n if n > 0 else None
    except (OSError, ValueError, IndexError, KeyError, subprocess.TimeoutExpired):
        return None


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--model", required=True)
    ap.add_argument("--data", default=os.path.join(REPO, "..", "shared", "data", "hh"))
    ap.add_argument("--figures", default="offline,stream,batch,train")
    ap.add_argument("--threads", type=int, default=min(CORES, 16))
    ap.add_argument("--seconds", type=float, default=1.5)
    ap.add_argument("--train-batches", type=int, default=4)
    ap.add_argument("--windows", type=int, default=0, help="epoch size (default: counted)")
    ap.add_argument("--onnx", default="", help="the model as ONNX: ONNX Runtime's figures too")
    args = ap.parse_args()
    figs = set(args.figures.split(","))
    torch.manual_seed(0)
    model = R.Model.load(args.model, dtype=torch.float32)
    model.eval()
    # ONNX Runtime at 1 thread and at all cores, up to 2 (the C figures').
    ort_threads = sorted({1, min(args.threads, 2)})
    if "offline" in figs:
        fig_offline(model, args.seconds)
        for nt in ort_threads:
            fig_onnx(args.onnx, "offline", nt, args.seconds)
    if "stream" in figs:
        fig_stream(model, args.seconds)
    # All cores as intra-op threads, and one thread: on a loaded machine
    # OpenMP's spinning threads can lose to one thread; the better of the two
    # is the peer's figure (docs/performance.md).
    tlist = sorted({1, args.threads})
    if "batch" in figs:
        for nt in tlist:
            fig_batch(model, nt, args.seconds)
        for nt in ort_threads:
            fig_onnx(args.onnx, "batch", nt, args.seconds)
    if "train" in figs:
        n = args.windows or count_windows(args.data)
        if not n:
            emit("train_epoch", args.threads, load1(), skipped="no window count (hh data?)")
        else:
            model.train()
            for nt in tlist:
                fig_train(model, nt, n, args.train_batches)


if __name__ == "__main__":
    main()
