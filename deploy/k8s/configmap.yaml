# Non-secret settings shared by the coordinator and the workers.
apiVersion: v1
kind: ConfigMap
metadata:
  name: dexgrasp-config
  labels:
    app.kubernetes.io/part-of: dexgrasp
data:
  DEXGRASP_LISTEN: "0.0.0.0:8080"
  DEXGRASP_GRPC_LISTEN: "0.0.0.0:50051"
  DEXGRASP_COORDINATOR: "http://dexgrasp-coordinator:50051"
  DEXGRASP_CONCURRENCY: "2"
  # Worker drain deadline after SIGTERM; below the worker pods' terminationGracePeriodSeconds.
  DEXGRASP_GRACE_SECONDS: "90"
  DEXGRASP_LOG_FORMAT: "json"
  DEXGRASP_LOG: "info"
