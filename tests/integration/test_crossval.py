"""scripts/crossval.sh's eval stage, run with a stand-in for reactgan that
records its calls: reactgan eval takes at most 16 model sets, so the stage
scores the shipped recipes in eval.json and every other recipe whose five
folds are done in groups of at most 16, each once, and skips the rest."""
import json
import os
import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

STUB = r"""#!/usr/bin/env bash
# records each call; eval writes a minimal eval JSON where --json says
echo "$*" >> "$CALLS"
if [ "$1" = eval ]; then
    while [ $# -gt 0 ]; do
        [ "$1" = --json ] && echo '{"window": 40, "stride": 20, "folds": [1, 2, 3, 4, 5], "rows": []}' > "$2"
        shift
    done
fi
"""


def recipes():
    text = (ROOT / "scripts" / "crossval.sh").read_text()
    m = re.search(r'CV_RECIPES:-([^}]*)\}', text)
    return m.group(1).split()


def test_eval_stage_groups_of_16(tmp_path):
    tool, calls, runs = tmp_path / "reactgan", tmp_path / "calls", tmp_path / "runs"
    tool.write_text(STUB)
    tool.chmod(0o755)
    cv = recipes()
    assert len(cv) > 32, "the default recipe list is what this test is about"
    done = [c for i, c in enumerate(cv) if i % 3 != 1]  # two thirds have their folds
    for c in done:
        (runs / c).mkdir(parents=True)
        for k in range(1, 6):
            (runs / c / f"fold{k}.safetensors").write_bytes(b"")
    for k in range(1, 6):  # a study's row: scored on its own, into decay.json
        (runs / "decay" / "h128").mkdir(parents=True, exist_ok=True)
        (runs / "decay" / "h128" / f"fold{k}.safetensors").write_bytes(b"")
    (runs / cv[1]).mkdir(parents=True, exist_ok=True)
    (runs / cv[1] / "fold1.safetensors").write_bytes(b"")  # four folds short: left out
    env = dict(os.environ, CALLS=str(calls), TOOL=str(tool), STAGES="eval",
               DATA=str(tmp_path), PYTHON="/usr/bin/python3")
    p = subprocess.run(["bash", str(ROOT / "scripts" / "crossval.sh"), str(runs)], env=env,
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    evals = [l.split() for l in calls.read_text().splitlines() if l.startswith("eval ")]
    jsons = [l[l.index("--json") + 1] for l in evals]
    assert jsons[-1] == str(runs / "decay.json") and evals[-1][evals[-1].index("--models") + 1] == \
        f"h128={runs}/decay/h128/fold{{k}}.safetensors"
    evals = evals[:-1]
    sets = [l[l.index("--models") + 1].split(",") for l in evals]
    assert all(len(s) <= 16 for s in sets), [len(s) for s in sets]
    named = [m.split("=")[0] for s in sets for m in s]
    assert sorted(named) == sorted(done), (sorted(set(done) - set(named)), sorted(set(named) - set(done)))
    shipped = {"hh8", "hh8-seeded", "hh8-online", "hh8-sampled"}
    assert {m.split("=")[0] for m in sets[0]} == shipped & set(done)
    assert evals[0][evals[0].index("--json") + 1] == str(runs / "eval.json")
    assert (runs / "tables.md").exists()


def test_eval_stage_without_shipped_folds(tmp_path):
    tool = tmp_path / "reactgan"
    tool.write_text(STUB)
    tool.chmod(0o755)
    env = dict(os.environ, CALLS=str(tmp_path / "calls"), TOOL=str(tool), STAGES="eval",
               DATA=str(tmp_path))
    p = subprocess.run(["bash", str(ROOT / "scripts" / "crossval.sh"), str(tmp_path / "runs")],
                       env=env, capture_output=True, text=True, timeout=120)
    assert p.returncode == 1 and "no shipped recipe has its five folds" in p.stderr, p.stderr


def test_plot_stage_draws_the_shipped_recipes(tmp_path):
    """The plot stage's fold-5 picture has the shipped recipes' curves, not
    one per folds-only recipe (there are dozens)."""
    py, calls = tmp_path / "python", tmp_path / "calls"
    py.write_text('#!/usr/bin/env bash\necho "$*" >> "$CALLS"\n')
    py.chmod(0o755)
    env = dict(os.environ, CALLS=str(calls), STAGES="plot", DATA=str(tmp_path), PYTHON=str(py))
    runs = tmp_path / "runs"
    p = subprocess.run(["bash", str(ROOT / "scripts" / "crossval.sh"), str(runs)], env=env,
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    lines = calls.read_text().splitlines()
    assert len(lines) == 2 and all(l.startswith("scripts/plot_curves.py ") for l in lines), lines
    shipped = ["hh8", "hh8-seeded", "hh8-online", "hh8-sampled"]
    assert lines[0].split()[1:] == [f"{runs}/ship/{c}.safetensors.curve.jsonl" for c in shipped] + \
        ["-o", "docs/img/curves-shipped.png"]
    assert lines[1].split()[1:] == [f"{runs}/{c}/fold5.safetensors.curve.jsonl" for c in shipped] + \
        ["-o", "docs/img/curves-fold5.png"]
