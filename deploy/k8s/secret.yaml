# Tokens and the database URL. Replace every value before applying, or create the Secret out of
# band (sealed-secrets, an external secrets operator, `kubectl create secret generic …`) and drop
# this file from kustomization.yaml.
#
# Managed PostgreSQL (RDS, Cloud SQL, Azure Database, …): point DEXGRASP_DATABASE_URL at it, e.g.
#   postgres://dexgrasp:PASSWORD@db.example.internal:5432/dexgrasp?sslmode=require
# PostgreSQL 15 or newer; the role needs CREATE on its database because the coordinator applies
# migrations at start. Set `wal_buffers` to 64MB in the service's parameters (parameter group,
# database flags): grasp ingestion is ~1.3 times faster than with the 4 MB a small
# shared_buffers implies. See docs/operations.md.
apiVersion: v1
kind: Secret
metadata:
  name: dexgrasp-secrets
  labels:
    app.kubernetes.io/part-of: dexgrasp
type: Opaque
stringData:
  DEXGRASP_DATABASE_URL: "postgres://dexgrasp:change-me@postgres.example.internal:5432/dexgrasp?sslmode=require"
  DEXGRASP_WORKER_TOKEN: "change-me-worker-token"
  DEXGRASP_OPERATOR_TOKEN: "change-me-operator-token"
  # Empty: reads on the REST API are public.
  DEXGRASP_READ_TOKEN: ""
