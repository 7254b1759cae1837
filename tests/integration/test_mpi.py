"""reactgan train over MPI ranks (make mpi; Debian's Open MPI): the same
weights as one process with as many threads, rank 0 alone writing, resume
on every rank, and a rank that dies ending the job with the last
checkpoint intact.  Skipped when build-mpi/reactgan or mpirun is missing
(tests/run builds it when mpicc is there)."""
import json
import os
import shutil
import signal
import struct
import subprocess
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
MPI_TOOL = ROOT / "build-mpi" / "reactgan"
TOOL = ROOT / "build" / "reactgan"
SMALL = ["--he", "16", "--ha", "32", "--hd", "64", "--hdisc", "16"]

pytestmark = pytest.mark.skipif(not MPI_TOOL.exists() or not shutil.which("mpirun"),
                                reason="build-mpi/reactgan (make mpi) or mpirun missing")

ENV = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1",
           OMPI_MCA_rmaps_base_oversubscribe="1")


def tensors(path):
    """The tensor bytes of a model file (its header names the output path)."""
    b = Path(path).read_bytes()
    n = struct.unpack("<Q", b[:8])[0]
    return b[8 + n:]


def train(args, ranks=None, threads=1, timeout=300):
    cmd = [str(MPI_TOOL), "train", *map(str, args), "--threads", str(threads)]
    if ranks:
        cmd = ["mpirun", "-np", str(ranks), *cmd]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=ENV)
    assert p.returncode == 0, p.stderr[-3000:]
    return p


@pytest.fixture(scope="module")
def synth(tmp_path_factory):
    d = tmp_path_factory.mktemp("mpisyn")
    subprocess.run([str(TOOL), "synth", "--skeleton", "hh8", "--out", str(d), "--per-class", "6",
                    "--seed", "3"], check=True, capture_output=True)
    return d


def common(synth, epochs=2):
    return ["--data", synth, "--format", "hh", *SMALL, "--stride", "20", "--epochs", epochs,
            "--seed", "7", "--checkpoint-every", "0", "--keep", "last", "--batch", "16",
            "--augment", "swap,warp", "--vel", "1", "--guide", "2"]


@pytest.mark.parametrize("ranks", [2, 4])
def test_ranks_equal_threads(synth, tmp_path, ranks):
    """P ranks of one thread each give, bit for bit, what one process of P
    threads gives: each rank takes the slice a thread would, and the slices'
    gradients are added in rank order (4 ranks oversubscribe two cores)."""
    one, many = tmp_path / "one.safetensors", tmp_path / "many.safetensors"
    train([*common(synth), "--out", one], threads=ranks)
    p = train([*common(synth), "--out", many], ranks=ranks)
    assert f"train: {ranks} ranks (" in p.stderr and "rank order (exact)" in p.stderr
    assert tensors(one) == tensors(many)
    # rank 0 alone writes: one curve line per epoch, one progress line each
    lines = Path(str(many) + ".curve.jsonl").read_text().splitlines()
    assert [json.loads(l)["epoch"] for l in lines] == [1, 2]
    assert p.stderr.count("epoch 2/2") == 1


def test_allreduce_is_reproducible(synth, tmp_path):
    """--allreduce: MPI_Allreduce's order, the same from run to run for a
    rank count.  Not equal to threads, and no small weight tolerance holds:
    RMSprop divides by √v, so a rounding-level difference in a gradient near
    zero moves a weight by up to the learning rate, and the GAN's steps
    amplify it (measured after 2 epochs: mean |Δw| 4% of mean |w|).  What
    holds is the training: the losses of the last epoch agree."""
    a, b, t = (tmp_path / f"{n}.safetensors" for n in "abt")
    train([*common(synth), "--allreduce", "--out", a], ranks=4)
    train([*common(synth), "--allreduce", "--out", b], ranks=4)
    train([*common(synth), "--out", t], threads=4)
    assert tensors(a) == tensors(b)
    import numpy as np
    wa, wt = (np.frombuffer(tensors(p), dtype=np.float32) for p in (a, t))
    rel = np.abs(wa - wt).mean() / np.abs(wt).mean()
    print(f"allreduce vs threads: max |dw| {np.abs(wa - wt).max():.3g}, mean |dw| / mean |w| {rel:.3g}")
    last = [json.loads(Path(str(p) + ".curve.jsonl").read_text().splitlines()[-1]) for p in (a, t)]
    for key in ("l1", "l_d"):
        assert last[0][key] == pytest.approx(last[1][key], rel=0.1), (key, last)


def test_resume_on_every_rank(synth, tmp_path):
    straight, halves = tmp_path / "straight.safetensors", tmp_path / "halves.safetensors"
    c = common(synth, epochs=4)
    train([*c, "--out", straight], ranks=2)
    p = train([*c, "--stop-after", "2", "--out", halves], ranks=2)
    assert p.stderr.count("stopped after epoch 2 of 4") == 1
    train([*c, "--resume", str(halves) + ".ckpt", "--out", halves], ranks=2)
    assert tensors(straight) == tensors(halves)


def rank_pids(rank):
    """The pids of the reactgan processes of MPI rank `rank`."""
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            if not (d / "cmdline").read_bytes().startswith(str(MPI_TOOL).encode()):
                continue
            env = (d / "environ").read_bytes().split(b"\0")
        except OSError:
            continue
        if f"OMPI_COMM_WORLD_RANK={rank}".encode() in env:
            out.append(int(d.name))
    return out


def test_a_dead_rank_ends_the_job_and_keeps_the_checkpoint(synth, tmp_path):
    out = tmp_path / "m.safetensors"
    ckpt = Path(str(out) + ".ckpt")
    args = [*common(synth, epochs=400), "--checkpoint-every", "1", "--out", out]
    p = subprocess.Popen(["mpirun", "-np", "2", str(MPI_TOOL), "train", *map(str, args),
                          "--threads", "1"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True, env=ENV)
    try:
        deadline = time.time() + 120
        while not ckpt.exists() and time.time() < deadline:
            time.sleep(0.2)
        assert ckpt.exists(), "no checkpoint within 120 s"
        time.sleep(0.5)
        victims = rank_pids(1)
        assert victims, "rank 1 not found"
        for pid in victims:
            os.kill(pid, signal.SIGKILL)
        _, err = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode != 0
    # mpirun says which rank died; the job does not hang
    assert "signal 9" in err or "Killed" in err or "exited on signal" in err, err[-2000:]
    info = subprocess.run([str(TOOL), "info", str(ckpt)], capture_output=True, text=True)
    assert info.returncode == 0, info.stderr
    assert "skeleton   hh8" in info.stdout
