# The model files, shared by every replica: a ReadWriteMany volume (NFS,
# CephFS, EFS, Filestore...; set storageClassName for yours), mounted
# read-only by the pods.  deploy/README.md shows how to fill it.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: reactd-models
  labels:
    app.kubernetes.io/name: reactd
spec:
  accessModes: ["ReadWriteMany"]
  resources:
    requests:
      storage: 1Gi
