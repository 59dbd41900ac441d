# Stateless workers: lease jobs from the coordinator over gRPC; they never talk to PostgreSQL.
# Scale with `kubectl -n dexgrasp scale deployment/dexgrasp-worker --replicas=N` (or an HPA on CPU).
apiVersion: apps/v1
kind: Deployment
metadata:
  name: dexgrasp-worker
  labels:
    app.kubernetes.io/name: dexgrasp-worker
    app.kubernetes.io/part-of: dexgrasp
spec:
  replicas: 2
  selector:
    matchLabels:
      app.kubernetes.io/name: dexgrasp-worker
  template:
    metadata:
      labels:
        app.kubernetes.io/name: dexgrasp-worker
        app.kubernetes.io/part-of: dexgrasp
    spec:
      # SIGTERM: the worker stops leasing, finishes held jobs and releases the rest. The grace
      # period must exceed the worker's drain deadline, or Kubernetes kills it mid-job (harmless —
      # the lease expires and the job is retried — but slower).
      terminationGracePeriodSeconds: 120
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
      containers:
        - name: worker
          image: dexgrasp
          args: ["worker"]
          env:
            - name: DEXGRASP_COORDINATOR
              valueFrom:
                configMapKeyRef:
                  name: dexgrasp-config
                  key: DEXGRASP_COORDINATOR
            - name: DEXGRASP_CONCURRENCY
              valueFrom:
                configMapKeyRef:
                  name: dexgrasp-config
                  key: DEXGRASP_CONCURRENCY
            - name: DEXGRASP_GRACE_SECONDS
              valueFrom:
                configMapKeyRef:
                  name: dexgrasp-config
                  key: DEXGRASP_GRACE_SECONDS
            - name: DEXGRASP_LOG_FORMAT
              valueFrom:
                configMapKeyRef:
                  name: dexgrasp-config
                  key: DEXGRASP_LOG_FORMAT
            - name: DEXGRASP_LOG
              valueFrom:
                configMapKeyRef:
                  name: dexgrasp-config
                  key: DEXGRASP_LOG
            - name: DEXGRASP_WORKER_TOKEN
              valueFrom:
                secretKeyRef:
                  name: dexgrasp-secrets
                  key: DEXGRASP_WORKER_TOKEN
          resources:
            requests:
              cpu: "2"
              memory: 1Gi
            limits:
              memory: 4Gi
          # No probes: the worker serves nothing (it is a gRPC client). A hung worker stops
          # heartbeating, its leases expire and its jobs are retried elsewhere.
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
