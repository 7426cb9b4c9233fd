# Who may reach the API: pods in namespaces labelled
#   pointmark.io/api-client=true
# (kubectl label namespace asset-pipeline pointmark.io/api-client=true), on
# the gRPC port only; nothing else, from inside or outside the cluster. The
# server opens no connection of its own, so all egress is denied too.
apiVersion: networking.k8s.io/v1
kind: NetworkPolicy
metadata:
  name: pointmark
  labels:
    app.kubernetes.io/name: pointmark
spec:
  podSelector:
    matchLabels:
      app.kubernetes.io/name: pointmark
  policyTypes: ["Ingress", "Egress"]
  ingress:
    - from:
        - namespaceSelector:
            matchLabels:
              pointmark.io/api-client: "true"
      ports:
        - protocol: TCP
          port: 50051
  egress: []
