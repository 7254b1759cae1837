"""The hh recordings as scripts/count_glitches.py and plot_placement.py read
them (docs/data.md): each annotated interaction's frames, actor and reactor
apart, in millimetres, as the files have them."""
import os
import sys

CLASSES = {"w": "waving", "s": "shaking", "r": "rocket", "p": "parachute"}


def load(path):
    """One user's frames [T][J][3] in millimetres."""
    with open(path) as f:
        rows = [[float(v) for v in line.split()[2:]] for line in f if line.strip()]
    return [[r[3 * j:3 * j + 3] for j in range(len(r) // 3)] for r in rows]


def recordings(data):
    """(class, pair, actor frames, reactor frames) inside each annotated
    interaction of annotation.txt, the leader as the actor.  A missing or
    unreadable dataset ends the script with a message naming the file."""
    try:
        yield from _read(data)
    except OSError as e:
        raise SystemExit(f"{os.path.basename(sys.argv[0])}: {e.filename}: {e.strerror} "
                         "(the hh recordings: docs/data.md)")


def _read(data):
    with open(os.path.join(data, "annotation.txt")) as f:
        for line in f:
            if not line.strip():
                continue
            c, pair, rec, start, stop, leader = line.split()
            base = os.path.join(data, CLASSES[c], f"pair_{pair}_rec_{rec}_user_")
            u1, u2 = load(base + "1.txt"), load(base + "2.txt")
            stop = min(int(stop), len(u1), len(u2))
            a, b = (u1, u2) if leader == "0" else (u2, u1)
            yield CLASSES[c], int(pair), a[int(start):stop], b[int(start):stop]
