# Voluntary disruptions (node drains, upgrades) keep at least two replicas.
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: reactd
  labels:
    app.kubernetes.io/name: reactd
spec:
  minAvailable: 2
  selector:
    matchLabels:
      app.kubernetes.io/name: reactd
