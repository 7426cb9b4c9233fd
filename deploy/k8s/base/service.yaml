apiVersion: v1
kind: Service
metadata:
  name: pointmark
  labels:
    app.kubernetes.io/name: pointmark
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: pointmark
  ports:
    - name: grpc
      port: 50051
      targetPort: grpc
      protocol: TCP
      appProtocol: grpc
