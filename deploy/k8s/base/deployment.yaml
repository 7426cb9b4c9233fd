# One replica, always: the escrow is a SQLite database on a ReadWriteOnce
# volume, and two servers must never open it at once. `Recreate` stops the
# old pod before the new one starts (a RollingUpdate would overlap them).
apiVersion: apps/v1
kind: Deployment
metadata:
  name: pointmark
  labels:
    app.kubernetes.io/name: pointmark
spec:
  replicas: 1
  strategy:
    type: Recreate
  selector:
    matchLabels:
      app.kubernetes.io/name: pointmark
  template:
    metadata:
      labels:
        app.kubernetes.io/name: pointmark
    spec:
      # The server drains in-flight Embed/Verify calls for up to
      # shutdown_grace_seconds (30) after SIGTERM; the kubelet must wait longer
      # before it sends SIGKILL.
      terminationGracePeriodSeconds: 45
      automountServiceAccountToken: false
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001        # makes the volume and the Secret files readable by the server
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: pointmark
          image: pointmark
          imagePullPolicy: IfNotPresent
          args: ["serve"]
          env:
            - name: POINTMARK_MASTER_KEY_FILE
              value: /etc/pointmark/master/master.key
            # First start only: the first admin token goes to this file on the
            # volume instead of the log. Read it, then delete it (docs/deploy.md).
            - name: POINTMARK_INIT_TOKEN_FILE
              value: /var/lib/pointmark/initial-admin-token
            - name: POINTMARK_LOG_LEVEL
              value: info
            # Heavy steps at once; match the CPU request.
            - name: POINTMARK_WORKERS
              value: "2"
            # TLS, always: bearer tokens never cross the pod network in clear.
            # The Secret pointmark-tls (tls-secret.yaml: cert-manager or
            # openssl) holds tls.crt, tls.key and ca.crt.
            - name: POINTMARK_TLS_CERT
              value: /etc/pointmark/tls/tls.crt
            - name: POINTMARK_TLS_KEY
              value: /etc/pointmark/tls/tls.key
          ports:
            - name: grpc
              containerPort: 50051
              protocol: TCP
          # The standard grpc.health.v1 check, by the image's own client over
          # TLS (kubelet's native gRPC probes cannot speak TLS). The server
          # reports NOT_SERVING while draining, which takes the pod out of the
          # Service before it stops. The certificate must name
          # pointmark.pointmark.svc (tls-secret.yaml).
          startupProbe:
            exec:
              command: &health ["pointmark", "health", "--server", "127.0.0.1:50051",
                                "--tls-ca", "/etc/pointmark/tls/ca.crt",
                                "--tls-server-name", "pointmark.pointmark.svc",
                                "--timeout", "4"]
            periodSeconds: 2
            timeoutSeconds: 5
            failureThreshold: 60   # up to 2 min to init/open the escrow
          readinessProbe:
            exec:
              command: *health
            periodSeconds: 10
            timeoutSeconds: 5
            failureThreshold: 2
          livenessProbe:
            exec:
              command: *health
            periodSeconds: 20
            timeoutSeconds: 5
            failureThreshold: 3
          resources:
            requests:
              cpu: "2"
              memory: 2Gi
            limits:
              # A 5M-point cloud (the default max_points) needs several GiB
              # for the patch eigen-decompositions; raise with max_points.
              memory: 8Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: data
              mountPath: /var/lib/pointmark
            - name: master-key
              mountPath: /etc/pointmark/master
              readOnly: true
            - name: tls
              mountPath: /etc/pointmark/tls
              readOnly: true
            - name: tmp
              mountPath: /tmp
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: pointmark-data
        - name: master-key
          secret:
            secretName: pointmark-master-key
            defaultMode: 0440
        - name: tls
          secret:
            secretName: pointmark-tls
            defaultMode: 0440
        - name: tmp
          emptyDir:
            sizeLimit: 1Gi
