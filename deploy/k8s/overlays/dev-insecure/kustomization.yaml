# DEV ONLY, INSECURE: plaintext gRPC, so admin and legal bearer tokens cross
# the pod network in clear. For a throwaway cluster (kind, minikube) without a
# certificate; never for an escrow that holds real assets.
#
#   kubectl apply -k deploy/k8s/overlays/dev-insecure
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - ../../base
patches:
  - path: plaintext.yaml
