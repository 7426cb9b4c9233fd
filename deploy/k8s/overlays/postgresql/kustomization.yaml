# Several replicas on one PostgreSQL (docs/deploy.md, "Replicas on
# PostgreSQL"; docs/storage.md, "Two backends"). TLS stays on, as in the base.
#
#   1. A PostgreSQL 15+ the pods can reach, and its URL in the Secret
#      pointmark-db-app, key `uri`: CloudNativePG makes exactly that Secret for
#      the Cluster in cnpg-cluster.yaml (kubectl apply -f it first); for a
#      managed service create it yourself (database-secret.yaml).
#   2. A ReadWriteMany storage class with flock across clients (NFSv4, CephFS).
#   3. kubectl apply -k deploy/k8s/overlays/postgresql
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - ../../base
patches:
  - path: replicas.yaml
  - path: shared-volume.yaml
  - path: egress.yaml
