# The base denies all egress (a server on SQLite opens no connection). Here the
# replicas must reach PostgreSQL, and DNS to resolve its Service. The rule
# selects the CloudNativePG Cluster's pods (cnpg-cluster.yaml); for a managed
# service outside the cluster, replace the podSelector with its ipBlock.
apiVersion: networking.k8s.io/v1
kind: NetworkPolicy
metadata:
  name: pointmark
spec:
  egress:
    - to:
        - podSelector:
            matchLabels:
              cnpg.io/cluster: pointmark-db
      ports:
        - protocol: TCP
          port: 5432
    - to:
        - namespaceSelector:
            matchLabels:
              kubernetes.io/metadata.name: kube-system
          podSelector:
            matchLabels:
              k8s-app: kube-dns
      ports:
        - protocol: UDP
          port: 53
        - protocol: TCP
          port: 53
