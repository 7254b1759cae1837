# Scale on CPU: inference is CPU-bound (requests.cpu in deployment.yaml is
# the 100 %).  Scaling down waits 5 minutes, and removes one pod a minute.
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: reactd
  labels:
    app.kubernetes.io/name: reactd
spec:
  scaleTargetRef:
    apiVersion: apps/v1
    kind: Deployment
    name: reactd
  minReplicas: 3
  maxReplicas: 12
  metrics:
    - type: Resource
      resource:
        name: cpu
        target:
          type: Utilization
          averageUtilization: 70
  behavior:
    scaleDown:
      stabilizationWindowSeconds: 300
      policies:
        - type: Pods
          value: 1
          periodSeconds: 60
