"""The distributed-training launchers of deploy/mpi/, checked statically (no
cluster here): the MPIJob has the MPI Operator's v2beta1 shape, its workers
and launcher share the volume the ranks read and write, and the command of
the MPIJob and of the Slurm script is one `reactgan train` accepts (every
flag is in its --help, and -np matches the workers x slots)."""
import os
import re
import shlex
import subprocess

import yaml

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
MPI = os.path.join(ROOT, "deploy", "mpi")
TOOL = os.path.join(ROOT, "build", "reactgan")


def train_flags():
    help_text = subprocess.run([TOOL, "train", "--help"], capture_output=True, text=True,
                               check=True).stdout
    return set(re.findall(r"^\s+(?:-\w, )?(--[\w-]+)", help_text, re.M))


def check_command(words):
    """The reactgan train part of a launcher's command line."""
    i = next(k for k, w in enumerate(words) if w.endswith("reactgan"))
    assert words[i + 1] == "train", words
    known = train_flags()
    for w in words[i + 2:]:
        if w.startswith("--"):
            assert w in known, f"reactgan train has no {w}"
    return words[:i]


def test_mpijob_shape():
    with open(os.path.join(MPI, "mpijob.yaml")) as f:
        job = yaml.safe_load(f)
    assert job["apiVersion"] == "kubeflow.org/v2beta1" and job["kind"] == "MPIJob"
    spec = job["spec"]
    assert set(spec) <= {"slotsPerWorker", "runPolicy", "mpiReplicaSpecs", "sshAuthMountPath",
                         "mpiImplementation", "launcherCreationPolicy"}
    assert set(spec["mpiReplicaSpecs"]) == {"Launcher", "Worker"}
    launcher, worker = spec["mpiReplicaSpecs"]["Launcher"], spec["mpiReplicaSpecs"]["Worker"]
    assert launcher["replicas"] == 1
    lc = launcher["template"]["spec"]["containers"][0]
    wc = worker["template"]["spec"]["containers"][0]
    assert lc["image"] == wc["image"], "launcher and workers must run the same build"
    # the ranks read the data and the checkpoint, and rank 0 writes, on one volume
    claims = {v["persistentVolumeClaim"]["claimName"]
              for t in (launcher, worker) for v in t["template"]["spec"]["volumes"]}
    assert len(claims) == 1
    mount = lc["volumeMounts"][0]["mountPath"]
    assert mount == wc["volumeMounts"][0]["mountPath"]
    script = " ".join(lc["args"])
    # the data and the model are on that volume, not in the image
    data = re.search(r"--data (\S+)", script).group(1)
    out = re.search(r"out=(\S+);", script).group(1)
    assert data.startswith(mount + "/") and out.startswith(mount + "/"), (data, out, mount)
    words = shlex.split(script.split("exec ", 1)[1].replace("$resume", "").replace("$out", "OUT"))
    pre = check_command(words)
    assert pre[0] == "mpirun"
    np_ = int(pre[pre.index("-np") + 1])
    assert np_ == worker["replicas"] * spec["slotsPerWorker"], "-np is not workers x slots"
    # --threads x slots within the worker's CPU limit
    threads = int(words[words.index("--threads") + 1])
    assert threads * spec["slotsPerWorker"] <= int(wc["resources"]["limits"]["cpu"])
    assert "--checkpoint-every" in words and "--resume" in script


def test_slurm_script():
    with open(os.path.join(MPI, "train.sbatch")) as f:
        text = f.read()
    assert text.startswith("#!/bin/bash")
    assert re.search(r"^#SBATCH --ntasks-per-node=\d+", text, re.M)
    cmd = text[text.index("\nsrun ") + 1:].replace("\\\n", " ")
    cmd = cmd.replace('"${resume[@]}"', "").replace('"$out"', "OUT")
    cmd = cmd.replace('"$SLURM_CPUS_PER_TASK"', "2")
    check_command(shlex.split(cmd.splitlines()[0]))
    assert subprocess.run(["bash", "-n", os.path.join(MPI, "train.sbatch")]).returncode == 0
