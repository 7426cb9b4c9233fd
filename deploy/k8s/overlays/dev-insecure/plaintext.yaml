# No TLS: drop the certificate, allow the plaintext listener on the pod's
# address, and probe with kubelet's native gRPC probes.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: pointmark
spec:
  template:
    spec:
      containers:
        - name: pointmark
          env:
            - name: POINTMARK_TLS_CERT
              $patch: delete
            - name: POINTMARK_TLS_KEY
              $patch: delete
            - name: POINTMARK_ALLOW_INSECURE_REMOTE
              value: "true"
          startupProbe:
            exec: null
            grpc:
              port: 50051
          readinessProbe:
            exec: null
            grpc:
              port: 50051
          livenessProbe:
            exec: null
            grpc:
              port: 50051
          volumeMounts:
            - mountPath: /etc/pointmark/tls
              $patch: delete
      volumes:
        - name: tls
          $patch: delete
