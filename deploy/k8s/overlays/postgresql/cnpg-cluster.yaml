# A PostgreSQL for the replicas, run by the CloudNativePG operator
# (https://cloudnative-pg.io; install the operator first). Not part of the
# kustomization: it needs the operator's CRD. Apply it before the overlay:
#
#   kubectl apply -f deploy/k8s/overlays/postgresql/cnpg-cluster.yaml
#
# The operator creates the database `pointmark`, owned by `pointmark`, and the
# Secret pointmark-db-app whose key `uri` the Deployment reads. Three
# instances: a primary and two streaming replicas with automatic failover; the
# Service pointmark-db-rw, which the URI names, always points at the primary.
apiVersion: postgresql.cnpg.io/v1
kind: Cluster
metadata:
  name: pointmark-db
  namespace: pointmark
spec:
  instances: 3
  imageName: ghcr.io/cloudnative-pg/postgresql:15
  bootstrap:
    initdb:
      database: pointmark
      owner: pointmark
      encoding: UTF8
  storage:
    size: 20Gi
