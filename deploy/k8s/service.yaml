# The replicas behind one cluster address, port 80.  A WebSocket stream is
# one TCP connection, so it stays on its pod without session affinity.
apiVersion: v1
kind: Service
metadata:
  name: reactd
  labels:
    app.kubernetes.io/name: reactd
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: reactd
  ports:
    - name: http
      port: 80
      targetPort: http
      protocol: TCP
