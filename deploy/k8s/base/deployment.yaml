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
            # Plaintext inside the cluster network. For TLS, mount a
            # certificate and set POINTMARK_TLS_CERT / POINTMARK_TLS_KEY
            # (and switch the probes to exec `pointmark health --tls-ca ...`,
            # since kubelet gRPC probes cannot speak TLS).
            - name: POINTMARK_ALLOW_INSECURE_REMOTE
              value: "true"
          ports:
            - name: grpc
              containerPort: 50051
              protocol: TCP
          # All three use the standard grpc.health.v1 service (Kubernetes >= 1.24).
          # The server reports NOT_SERVING while draining, which takes the pod
          # out of the Service before it stops.
          startupProbe:
            grpc:
              port: 50051
            periodSeconds: 2
            failureThreshold: 60   # up to 2 min to init/open the escrow
          readinessProbe:
            grpc:
              port: 50051
            periodSeconds: 10
            timeoutSeconds: 5
            failureThreshold: 2
          livenessProbe:
            grpc:
              port: 50051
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
        - name: tmp
          emptyDir:
            sizeLimit: 1Gi
