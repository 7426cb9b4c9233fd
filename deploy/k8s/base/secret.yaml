# The escrow master key (32 bytes as 64 hex characters). Every stored key and
# the audit MAC derive from it: lose it and the escrow cannot be opened; leak
# it together with a database copy and the watermark keys are exposed.
#
# Create it once, from a fresh random key, without writing it to disk:
#
#   kubectl create namespace pointmark
#   kubectl -n pointmark create secret generic pointmark-master-key \
#     --from-literal=master.key="$(openssl rand -hex 32)"
#
# and back it up (kubectl -n pointmark get secret pointmark-master-key -o yaml)
# somewhere other than the cluster. This file is the shape for reference and
# GitOps tools with sealed/external secrets; never commit a real value.
apiVersion: v1
kind: Secret
metadata:
  name: pointmark-master-key
  namespace: pointmark
type: Opaque
stringData:
  master.key: "REPLACE-WITH-OUTPUT-OF-openssl-rand-hex-32"
