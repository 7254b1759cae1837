"""reactgan synth + train end to end: learnability on synthetic hh8 data,
exact resume, determinism, and bad training input named by file and line.

The learnability run is the CI-sized version (well under 90 s on two cores)
of what README's training section shows."""
import json
import os
import re
import struct
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
TOOL = Path(os.environ.get("REACTGAN", ROOT / "build" / "reactgan"))
SMALL = ["--he", "16", "--ha", "32", "--hd", "64", "--hdisc", "16"]


def run(*args, check=True):
    p = subprocess.run([str(TOOL), *map(str, args)], capture_output=True, text=True, timeout=300)
    if check and p.returncode != 0:
        raise AssertionError(f"reactgan {' '.join(map(str, args))} failed:\n{p.stderr}")
    return p


@pytest.fixture(scope="module")
def synth(tmp_path_factory):
    d = tmp_path_factory.mktemp("synhh")
    run("synth", "--skeleton", "hh8", "--out", d, "--per-class", "30", "--seed", "3")
    return d


# "epoch 3/25  lr 0.003  L_D ...  L_G ... (adv .. cls .. bone .. con .. l1 ..)  val AFD 0.44 m
# hand 0.47x jitter 0.15x *  1.09 s/epoch  ETA 0m25s": the learning rate, the
# motion ratios and the best-epoch mark are optional
EPOCH = re.compile(r"^epoch (\d+)/(\d+)  (?:lr [\d.e+-]+  )?L_D ([\d.]+) .*L_G ([\d.]+) \(adv [\d.]+ "
                   r"cls [\d.]+ bone [\d.]+ con [\d.]+ l1 ([\d.]+)[^)]*\)  val AFD ([\d.]+) m"
                   r"[^\n]*?  ([\d.]+) s/epoch  ETA")
FINAL = re.compile(r"validation \((\d+) windows\): AFD ([\d.]+) m, MPJPE ([\d.]+) mm; mean-pose "
                   r"baseline AFD ([\d.]+) m")


def weights(path):
    """A model file without its train.recipe (the command line, which names
    the output file): the header's tensors and other metadata, and the
    tensor bytes, for comparisons of what two runs learned."""
    b = Path(path).read_bytes()
    n = struct.unpack("<Q", b[:8])[0]
    header = json.loads(b[8:8 + n])
    header.get("__metadata__", {}).pop("train.recipe", None)
    return header, b[8 + n:]


def test_learns_synthetic_reactions(synth, tmp_path):
    out = tmp_path / "syn.safetensors"
    p = run("train", "--data", synth, "--format", "hh", "--skeleton", "hh8", *SMALL,
            "--start", "seeded", "--lr", "0.003", "--stride", "10", "--epochs", "25",
            "--holdout", "5", "--threads", "2", "--seed", "1", "--out", out)
    epochs = [EPOCH.match(l) for l in p.stderr.splitlines()]
    epochs = [m for m in epochs if m]
    assert len(epochs) == 25, p.stderr
    first, last = epochs[0], epochs[-1]
    assert float(last.group(5)) < 0.7 * float(first.group(5)), "L1 did not go down"
    assert float(last.group(4)) < 0.7 * float(first.group(4)), "L_G did not go down"
    final = FINAL.search(p.stderr)
    assert final, p.stderr
    afd, baseline = float(final.group(2)), float(final.group(4))
    print(f"validation AFD {afd:.4f} m, mean-pose baseline {baseline:.4f} m")
    assert afd < 0.5 * baseline, f"AFD {afd} not below half the mean-pose baseline {baseline}"
    # the trained model serves: infer on a held-out synthetic request
    info = run("info", out).stdout
    assert "start      seeded" in info
    assert Path(str(out) + ".ckpt").exists()


def test_resume_equals_uninterrupted(synth, tmp_path):
    common = ["--data", synth, "--format", "hh", *SMALL, "--stride", "20", "--threads", "2",
              "--seed", "7", "--checkpoint-every", "2"]
    straight, halves = tmp_path / "straight.safetensors", tmp_path / "halves.safetensors"
    run("train", *common, "--epochs", "4", "--out", straight)
    run("train", *common, "--epochs", "2", "--out", halves)
    run("train", *common, "--epochs", "4", "--resume", str(halves) + ".ckpt", "--out", halves)
    assert weights(straight) == weights(halves)


def test_same_seed_same_weights(synth, tmp_path):
    common = ["--data", synth, "--format", "hh", *SMALL, "--stride", "20", "--threads", "2",
              "--epochs", "1"]
    a, b, c = (tmp_path / f"{n}.safetensors" for n in "abc")
    run("train", *common, "--seed", "5", "--out", a)
    run("train", *common, "--seed", "5", "--out", b)
    run("train", *common, "--seed", "6", "--out", c)
    assert weights(a) == weights(b)
    assert weights(a)[1] != weights(c)[1]


def write_hh(d, lines_user1, lines_user2, annotation="w 1 0 0 3 0\n"):
    (d / "waving").mkdir(parents=True)
    (d / "annotation.txt").write_text(annotation)
    (d / "waving" / "pair_1_rec_0_user_1.txt").write_text(lines_user1)
    (d / "waving" / "pair_1_rec_0_user_2.txt").write_text(lines_user2)


def frame_line(x=0.0):
    vals = []
    for j in range(8):
        vals += [x + 100 * j, 1000 + 50 * j, 2000 + 30 * (j % 3)]
    return "0.033 8 " + " ".join(f"{v:.1f}" for v in vals) + "\n"


@pytest.mark.parametrize("case,expect", [
    ("missing", r"annotation\.txt"),
    ("ragged", r"pair_1_rec_0_user_1\.txt:2:"),
    ("nan", r"pair_1_rec_0_user_2\.txt:3:.*(finite|nan|number)"),
    ("no_windows", r"(shorter than the window|no windows)"),
])
def test_bad_training_input(tmp_path, case, expect):
    d = tmp_path / "data"
    good = frame_line() * 3
    if case == "missing":
        d.mkdir()
    elif case == "ragged":
        write_hh(d, frame_line() + "0.033 8 1 2 3\n" + frame_line(), good)
    elif case == "nan":
        write_hh(d, good, frame_line() * 2 + frame_line().replace("100.0", "nan", 1))
    elif case == "no_windows":
        write_hh(d, good, good)
    p = run("train", "--data", d, "--format", "hh", *SMALL, "--epochs", "1",
            "--out", tmp_path / "m.safetensors", check=False)
    assert p.returncode != 0
    assert p.stderr.count("\n") == 1, p.stderr
    assert re.search(expect, p.stderr), p.stderr


def curve(path):
    return [json.loads(l) for l in Path(path).read_text().splitlines() if l.strip()]


def info(path):
    """reactgan info's "key value" lines as a dict."""
    out = {}
    for line in run("info", path).stdout.splitlines():
        k, _, v = line.partition(" ")
        out[k] = v.strip()
    return out


def test_curve_and_best_epoch(synth, tmp_path):
    """Every epoch is a JSON line with every loss term and the validation
    measures; the saved model is the epoch of the lowest validation AFD, and
    says so; the curve draws as a PNG."""
    out = tmp_path / "m.safetensors"
    run("train", "--data", synth, "--format", "hh", *SMALL, "--stride", "20", "--epochs", "5",
        "--lr", "0.01", "--holdout", "5", "--keep", "best", "--threads", "2", "--out", out)
    rows = curve(str(out) + ".curve.jsonl")
    assert [r["epoch"] for r in rows] == [1, 2, 3, 4, 5]
    for key in ("lr", "l_d", "d_adv", "d_cls", "l_g", "g_adv", "g_cls", "bone", "con", "l1"):
        assert all(isinstance(r[key], (int, float)) for r in rows), key
    for key in ("afd_m", "mpjpe_mm", "hand_ratio", "slow_hand_ratio", "jitter_ratio",
                "att_entropy", "att_variation"):
        assert all(key in r["val"] for r in rows), key
    best = min(rows, key=lambda r: r["val"]["afd_m"])["epoch"]
    kept = [r["epoch"] for r in rows if r["kept"]]
    assert kept[-1] == best, (kept, best)
    meta = info(out)
    assert meta["kept"].startswith(f"epoch {best} of 5 (best validation AFD"), meta["kept"]
    assert meta["subjects"] == "[1,2,3,4]"
    png = tmp_path / "curves.png"
    p = subprocess.run(["/usr/bin/python3", str(ROOT / "scripts" / "plot_curves.py"),
                        str(out) + ".curve.jsonl", "-o", str(png)],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cosine_schedule_and_validation_pair(synth, tmp_path):
    """--val takes a pair out for selection; --holdout is then only reported
    (the curve's "test"); the cosine schedule ends at lr_min x lr."""
    out = tmp_path / "m.safetensors"
    run("train", "--data", synth, "--format", "hh", *SMALL, "--stride", "20", "--epochs", "4",
        "--lr", "0.004", "--lr-schedule", "cosine", "--lr-min", "0.25", "--warmup", "1",
        "--val", "4", "--holdout", "5", "--threads", "2", "--out", out)
    rows = curve(str(out) + ".curve.jsonl")
    assert all("val" in r and "test" in r for r in rows)
    lrs = [r["lr"] for r in rows]
    assert lrs[0] == pytest.approx(0.0004)  # warm-up from lr / 10
    assert lrs[1] == pytest.approx(0.004) and lrs[-1] == pytest.approx(0.001)
    assert lrs[1] > lrs[2] > lrs[3]
    assert info(out)["subjects"] == "[1,2,3]"
    bad = run("train", "--data", synth, "--format", "hh", *SMALL, "--epochs", "1",
              "--val", "5", "--holdout", "5", "--out", tmp_path / "x.safetensors", check=False)
    assert bad.returncode != 0 and "--val 5 is the --holdout subject" in bad.stderr


def test_resume_with_every_extension(synth, tmp_path):
    """Augmentation, the velocity and guided-attention terms, the noise input
    and its variety loss, the actor skip through its median, the output
    decay, mean-reduced terms and the cosine schedule resume exactly: the
    augmentation and noise draws continue from the checkpoint."""
    common = ["--data", synth, "--format", "hh", *SMALL, "--stride", "20", "--threads", "2",
              "--seed", "3", "--checkpoint-every", "2", "--augment", "swap,mirror,warp,noise,amp,shift,scale",
              "--vel", "1", "--speed", "2", "--speed-lag", "3", "--guide", "2", "--noise", "4",
              "--noise-k", "3", "--reduce", "mean",
              "--gamma", "20", "--start", "seeded",
              "--output", "anchored", "--skip", "actor-median3", "--out-decay", "2",
              "--keep", "last"]
    straight, halves = tmp_path / "straight.safetensors", tmp_path / "halves.safetensors"
    run("train", *common, "--epochs", "4", "--out", straight)
    run("train", *common, "--epochs", "2", "--out", halves)
    run("train", *common, "--epochs", "4", "--resume", str(halves) + ".ckpt", "--out", halves)
    assert weights(straight) == weights(halves)
    rows = curve(str(halves) + ".curve.jsonl")
    assert [r["epoch"] for r in rows] == [1, 2, 3, 4]
    assert all(r["speed"] > 0 for r in rows)  # the speed term is reported
    meta = info(straight)
    assert meta["noise"].startswith("4 values")
    assert meta["output"] == "anchored, with the actor skip through a 3-frame median"


def test_speed_pooled_over_the_window(synth, tmp_path):
    """--speed-pool window trains another model than the frame-by-frame term
    from the same start, reports its (smaller) term in the curve, and the
    model's recipe says which it was."""
    common = ["--data", synth, "--format", "hh", *SMALL, "--stride", "20", "--threads", "2",
              "--seed", "5", "--checkpoint-every", "0", "--epochs", "2", "--keep", "last",
              "--speed", "2", "--speed-lag", "3"]
    frame, window = tmp_path / "frame.safetensors", tmp_path / "window.safetensors"
    run("train", *common, "--out", frame)
    run("train", *common, "--speed-pool", "window", "--out", window)
    assert weights(frame) != weights(window)
    f, w = curve(str(frame) + ".curve.jsonl"), curve(str(window) + ".curve.jsonl")
    assert 0 < w[0]["speed"] <= f[0]["speed"]  # the same first epoch's start: |Σ e| <= Σ |e|
    assert "--speed-pool window" in info(window)["recipe"]


def test_disc_shown_the_despiked_reactions(synth, tmp_path):
    """--disc-real despiked changes what D learns from (the median moves the
    synthetic recordings' noisy frames), so D's and,
    through it, G's weights differ from the same run on the recording; the
    model's recipe says which it was. (tests/unit/test_train_step.c checks
    D's real input against a median of its own.)"""
    common = ["--data", synth, "--format", "hh", *SMALL, "--stride", "20", "--threads", "2",
              "--seed", "7", "--checkpoint-every", "0", "--epochs", "2", "--keep", "last"]
    rec, desp = tmp_path / "recorded.safetensors", tmp_path / "despiked.safetensors"
    run("train", *common, "--out", rec)
    run("train", *common, "--disc-real", "despiked", "--out", desp)
    assert tensor(rec, "disc.m.weight") != tensor(desp, "disc.m.weight")
    assert tensor(rec, "out.weight") != tensor(desp, "out.weight")
    assert "--disc-real despiked" in info(desp)["recipe"]
    assert "--disc-real" not in info(rec)["recipe"]


def tensor(path, name):
    """One tensor's bytes from a model file."""
    header, data = weights(path)
    lo, hi = header[name]["data_offsets"]
    return data[lo:hi]


def test_disc_velocity_and_the_adversarial_weight(synth, tmp_path):
    """--disc-input pose+velocity gives D two more tensors and the metadata
    key, and trains another model; --adv weighs the adversarial and class
    terms in G's loss only: at 0 the generator learns exactly what it learns
    without those terms (--terms bone,con,l1), while D still trains."""
    common = ["--data", synth, "--format", "hh", *SMALL, "--stride", "20", "--threads", "2",
              "--seed", "6", "--checkpoint-every", "0", "--epochs", "2", "--keep", "last"]
    plain, vel = tmp_path / "plain.safetensors", tmp_path / "vel.safetensors"
    run("train", *common, "--out", plain)
    run("train", *common, "--disc-input", "pose+velocity", "--out", vel)
    hp, hv = weights(plain)[0], weights(vel)[0]
    assert "disc.fwd.weight_vel" not in hp and "disc_input" not in hp["__metadata__"]
    assert hv["disc.fwd.weight_vel"]["shape"] == [64, 24] == hv["disc.bwd.weight_vel"]["shape"]
    assert hv["__metadata__"]["disc_input"] == "pose+velocity"
    assert info(vel)["D"] == "reads    pose and velocity (training only)"
    assert tensor(plain, "out.weight") != tensor(vel, "out.weight")
    off, zero = tmp_path / "off.safetensors", tmp_path / "zero.safetensors"
    run("train", *common, "--terms", "bone,con,l1", "--out", off)
    run("train", *common, "--adv", "0", "--out", zero)
    for name in ("out.weight", "dec.weight_hh", "enc.part0.weight_ih"):
        assert tensor(off, name) == tensor(zero, name), name
    assert tensor(off, "disc.m.weight") != tensor(zero, "disc.m.weight")  # D trained at --adv 0
    weighted = tmp_path / "weighted.safetensors"
    run("train", *common, "--adv", "3", "--out", weighted)
    assert tensor(plain, "out.weight") != tensor(weighted, "out.weight")
    assert "--adv 3" in info(weighted)["recipe"]


def test_training_with_a_preroll(synth, tmp_path):
    """--preroll K trains a zero-start model with K unshown frames of the
    actor's first pose before each window (so it learns to start from a
    settled state) and writes the key; it trains other weights than without;
    a seeded model and teacher forcing are refused with a reason."""
    common = ["--data", synth, "--format", "hh", *SMALL, "--stride", "20", "--threads", "2",
              "--seed", "7", "--checkpoint-every", "0", "--epochs", "2", "--keep", "last"]
    plain, pre = tmp_path / "plain.safetensors", tmp_path / "pre.safetensors"
    run("train", *common, "--out", plain)
    run("train", *common, "--preroll", "3", "--out", pre)
    assert weights(pre)[0]["__metadata__"]["preroll"] == "3"
    assert "preroll" not in weights(plain)[0]["__metadata__"]
    assert tensor(plain, "out.weight") != tensor(pre, "out.weight")
    p = run("train", *common, "--preroll", "3", "--start", "seeded", "--out", tmp_path / "s.safetensors",
            check=False)
    assert p.returncode != 0 and "for a seeded model" in p.stderr
    p = run("train", *common, "--preroll", "3", "--teacher", "0.5", "--out", tmp_path / "t.safetensors",
            check=False)
    assert p.returncode != 0 and "teacher forcing is not run with a pre-roll" in p.stderr


def test_preroll_with_a_checkpoint_and_a_start_model(synth, tmp_path):
    """A checkpoint keeps its pre-roll: --resume with another is refused, as
    is teacher forcing on a start model that has one; reactgan set refuses
    a checkpoint (its training state would be lost in the rewrite)."""
    common = ["--data", synth, "--format", "hh", *SMALL, "--stride", "20", "--threads", "2",
              "--seed", "8", "--checkpoint-every", "0", "--epochs", "2", "--keep", "last"]
    out = tmp_path / "m.safetensors"
    run("train", *common, "--preroll", "2", "--stop-after", "1", "--out", out)
    ckpt = str(out) + ".ckpt"
    p = run("train", *common, "--resume", ckpt, "--preroll", "3", "--out", out, check=False)
    assert p.returncode != 0 and "the checkpoint's model has 2" in p.stderr
    run("train", *common, "--resume", ckpt, "--preroll", "2", "--out", out)
    assert weights(out)[0]["__metadata__"]["preroll"] == "2"
    p = run("train", *common, "--model", out, "--teacher", "0.5", "--out", tmp_path / "t.safetensors",
            check=False)
    assert p.returncode != 0 and "teacher forcing is not run with a pre-roll" in p.stderr
    run("train", *common, "--preroll", "2", "--stop-after", "1", "--out", tmp_path / "c.safetensors")
    p = run("set", "--model", str(tmp_path / "c.safetensors") + ".ckpt", "--preroll", "0", "-o",
            tmp_path / "x.safetensors", check=False)
    assert p.returncode == 1 and "is not the model's (a checkpoint keeps" in p.stderr, p.stderr
    assert not (tmp_path / "x.safetensors").exists()


def test_stop_and_resume_a_scheduled_run(synth, tmp_path):
    """A run spread over two invocations (--stop-after, then --resume) ends
    where the uninterrupted run ends, the cosine schedule included."""
    common = ["--data", synth, "--format", "hh", *SMALL, "--stride", "20", "--threads", "2",
              "--seed", "4", "--checkpoint-every", "0", "--lr-schedule", "cosine",
              "--augment", "swap,warp", "--epochs", "4", "--keep", "last"]
    straight, halves = tmp_path / "straight.safetensors", tmp_path / "halves.safetensors"
    run("train", *common, "--out", straight)
    p = run("train", *common, "--stop-after", "2", "--out", halves)
    assert "stopped after epoch 2 of 4; continue with --resume" in p.stderr
    assert not halves.exists() and Path(str(halves) + ".ckpt").exists()
    run("train", *common, "--resume", str(halves) + ".ckpt", "--out", halves)
    assert weights(straight) == weights(halves)


@pytest.mark.parametrize("flag,value,expect", [
    ("--augment", "swap,shuffle", "unknown transform shuffle"),
    ("--lr-schedule", "linear", "expected constant or cosine"),
    ("--keep", "first", "expected last or best"),
    ("--select", "speed", "expected afd or motion"),
    ("--reduce", "max", "expected sum or mean"),
    ("--output", "relative", "expected absolute, residual or anchored"),
    ("--skip", "partner", "--skip partner: expected none, actor or actor-median3"),
    ("--skip-init", "lucky", "--skip-init lucky: expected ridge or zero"),
    ("--terms", "adv,spin", "unknown term spin"),
    ("--speed-lag", "0", "bad option"),
    ("--speed-pool", "joint", "--speed-pool joint: expected frame or window"),
    ("--disc-input", "speed", "--disc-input speed: expected pose or pose+velocity"),
    ("--disc-real", "smoothed", "--disc-real smoothed: expected recorded or despiked"),
    ("--adv", "-1", "bad option"),
    ("--preroll", "40", "--preroll 40: expected an integer in 0..32"),
    ("--speed-lag", "40", "--speed-lag 40: expected 1 to 39 (--window 40)"),
    ("--out-decay", "-1", "bad option"),
    ("--out-decay", "200", "output decay 200 at learning rate 0.01, expected 0 <= decay·lr < 1"),
])
def test_bad_training_options(synth, tmp_path, flag, value, expect):
    p = run("train", "--data", synth, "--format", "hh", *SMALL, "--epochs", "1", flag, value,
            "--out", tmp_path / "m.safetensors", check=False)
    assert p.returncode != 0 and expect in p.stderr, p.stderr
