# Data-parallel `reactgan train` on Kubernetes with the Kubeflow MPI Operator
# (v2beta1; docs/training.md).  The launcher runs mpirun, which starts one
# rank on every worker over SSH (the operator sets that up); every rank
# reads the data and the checkpoint from the shared volume, rank 0 writes
# the model, the checkpoint and the curve there.  Re-applying the job after
# a failure resumes from the last checkpoint (the script adds --resume when
# one exists).
#   kubectl apply -f deploy/mpi/mpijob.yaml
apiVersion: kubeflow.org/v2beta1
kind: MPIJob
metadata:
  name: reactgan-train
spec:
  slotsPerWorker: 1
  runPolicy:
    cleanPodPolicy: Running
    backoffLimit: 0
  mpiReplicaSpecs:
    Launcher:
      replicas: 1
      template:
        spec:
          restartPolicy: Never
          containers:
            - name: launcher
              image: reactd-mpi:latest
              command: ["/bin/sh", "-c"]
              args:
                - >-
                  out=/train/runs/hh8.safetensors;
                  resume=; [ -f "$out.ckpt" ] && resume="--resume $out.ckpt";
                  exec mpirun -np 4 --bind-to none
                  /usr/local/bin/reactgan train --data /train/data/hh --format hh
                  --epochs 100 --lr 0.01 --lr-schedule cosine --guide 5 --keep last
                  --threads 2 --checkpoint-every 5 $resume --out $out
              volumeMounts:
                - name: work
                  mountPath: /train
              resources:
                requests:
                  cpu: 100m
                  memory: 256Mi
          volumes:
            - name: work
              persistentVolumeClaim:
                claimName: reactgan-work
    Worker:
      replicas: 4
      template:
        spec:
          containers:
            - name: worker
              image: reactd-mpi:latest
              volumeMounts:
                - name: work
                  mountPath: /train
              resources:
                requests:
                  cpu: "2"
                  memory: 2Gi
                limits:
                  cpu: "2"
                  memory: 4Gi
          volumes:
            - name: work
              persistentVolumeClaim:
                claimName: reactgan-work
