# kubectl apply -k deploy/k8s/base   (after creating the Secrets pointmark-master-key,
# secret.yaml, and pointmark-tls, tls-secret.yaml). TLS is always on here; a
# plaintext setup for a throwaway cluster is the overlay overlays/dev-insecure.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
namespace: pointmark
resources:
  - namespace.yaml
  - pvc.yaml
  - deployment.yaml
  - service.yaml
  - networkpolicy.yaml
# secret.yaml and tls-secret.yaml are deliberately not listed: a real key must
# never be committed. Create the Secrets with kubectl as they show.
images:
  - name: pointmark
    newName: registry.example.com/pointmark
    newTag: "0.1.0"
