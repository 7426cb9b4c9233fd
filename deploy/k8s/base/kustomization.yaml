# kubectl apply -k deploy/k8s   (after creating the master-key Secret; see secret.yaml)
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
namespace: pointmark
resources:
  - namespace.yaml
  - pvc.yaml
  - deployment.yaml
  - service.yaml
# secret.yaml is deliberately not listed: a real key must never be committed.
# Create the Secret with kubectl as shown in secret.yaml.
images:
  - name: pointmark
    newName: registry.example.com/pointmark
    newTag: "0.1.0"
