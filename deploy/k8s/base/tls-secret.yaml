# The server's TLS certificate, as a kubernetes.io/tls Secret with tls.crt,
# tls.key and ca.crt (the CA that clients and the probes trust). The
# certificate must name pointmark.pointmark.svc, the name the probes and
# in-cluster clients use (and any external name you publish).
#
# With cert-manager, a Certificate makes and renews it (the issuer is yours):
#
#   apiVersion: cert-manager.io/v1
#   kind: Certificate
#   metadata: {name: pointmark, namespace: pointmark}
#   spec:
#     secretName: pointmark-tls
#     dnsNames: [pointmark.pointmark.svc, pointmark.pointmark.svc.cluster.local]
#     issuerRef: {name: my-ca-issuer, kind: ClusterIssuer}
#
# Without it, with openssl (a self-signed certificate that is its own CA):
#
#   openssl req -x509 -newkey ec -pkeyopt ec_paramgen_curve:P-256 -nodes -days 825 \
#     -subj /CN=pointmark.pointmark.svc -keyout tls.key -out tls.crt \
#     -addext subjectAltName=DNS:pointmark.pointmark.svc,DNS:pointmark.pointmark.svc.cluster.local
#   kubectl -n pointmark create secret generic pointmark-tls --type=kubernetes.io/tls \
#     --from-file=tls.crt --from-file=tls.key --from-file=ca.crt=tls.crt
#
# This file is the shape for reference; like secret.yaml it is not applied by
# kustomize, and a real key is never committed.
apiVersion: v1
kind: Secret
metadata:
  name: pointmark-tls
  namespace: pointmark
type: kubernetes.io/tls
stringData:
  tls.crt: "REPLACE-WITH-PEM-CERTIFICATE"
  tls.key: "REPLACE-WITH-PEM-PRIVATE-KEY"
  ca.crt: "REPLACE-WITH-PEM-CA-CERTIFICATE"
