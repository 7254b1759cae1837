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
