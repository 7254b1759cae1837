# reactd's flags, as the REACTD_* environment variables of every pod
# (reactd --help lists them all).  After a change:
#   kubectl apply -f configmap.yaml && kubectl rollout restart deployment/reactd
apiVersion: v1
kind: ConfigMap
metadata:
  name: reactd-config
  labels:
    app.kubernetes.io/name: reactd
data:
  REACTD_HOST: "0.0.0.0"
  REACTD_PORT: "8080"
  REACTD_MODELS: "/models"
  REACTD_THREADS: "2"
  REACTD_MAX_BODY: "8388608"
  REACTD_MAX_FRAMES: "1024"
  REACTD_TIMEOUT: "30"
  REACTD_LOG_FORMAT: "json"
  # keep below terminationGracePeriodSeconds minus the preStop sleep
  REACTD_DRAIN_TIMEOUT: "10"
