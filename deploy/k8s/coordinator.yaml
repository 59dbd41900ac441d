# The coordinator: scheduler, the workers' gRPC service (50051) and the REST API (8080).
# Several replicas against one database are safe (claims are fenced, DAG expansion idempotent).
apiVersion: apps/v1
kind: Deployment
metadata:
  name: dexgrasp-coordinator
  labels:
    app.kubernetes.io/name: dexgrasp-coordinator
    app.kubernetes.io/part-of: dexgrasp
spec:
  replicas: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: dexgrasp-coordinator
  template:
    metadata:
      labels:
        app.kubernetes.io/name: dexgrasp-coordinator
        app.kubernetes.io/part-of: dexgrasp
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "8080"
        prometheus.io/path: "/metrics"
    spec:
      terminationGracePeriodSeconds: 30
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
      containers:
        - name: coordinator
          image: dexgrasp
          args: ["coordinator"]
          envFrom:
            - configMapRef:
                name: dexgrasp-config
            - secretRef:
                name: dexgrasp-secrets
          ports:
            - name: http
              containerPort: 8080
            - name: grpc
              containerPort: 50051
          livenessProbe:
            httpGet:
              path: /healthz
              port: http
            periodSeconds: 10
            failureThreshold: 3
          readinessProbe:
            httpGet:
              path: /readyz
              port: http
            periodSeconds: 5
            failureThreshold: 2
          startupProbe:
            httpGet:
              path: /healthz
              port: http
            periodSeconds: 2
            failureThreshold: 60
          resources:
            requests:
              cpu: 500m
              memory: 512Mi
            limits:
              memory: 2Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
          # Batch uploads are parsed from a temporary directory.
          volumeMounts:
            - name: tmp
              mountPath: /tmp
      volumes:
        - name: tmp
          emptyDir:
            sizeLimit: 1Gi
---
apiVersion: v1
kind: Service
metadata:
  name: dexgrasp-coordinator
  labels:
    app.kubernetes.io/name: dexgrasp-coordinator
    app.kubernetes.io/part-of: dexgrasp
spec:
  selector:
    app.kubernetes.io/name: dexgrasp-coordinator
  ports:
    - name: http
      port: 8080
      targetPort: http
    - name: grpc
      port: 50051
      targetPort: grpc
      appProtocol: kubernetes.io/h2c
