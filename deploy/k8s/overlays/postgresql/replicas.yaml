# Three replicas on one database and one shared blob volume. Rolling updates
# are safe here (with SQLite they are not: the base uses Recreate), and a
# replica that dies mid-Embed loses nothing acknowledged; clients retry
# UNAVAILABLE on another replica with the same external id.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: pointmark
spec:
  replicas: 3
  strategy:
    $retainKeys: [type, rollingUpdate]
    type: RollingUpdate
    rollingUpdate:
      maxUnavailable: 1
      maxSurge: 1
  template:
    spec:
      containers:
        - name: pointmark
          env:
            # The rows in PostgreSQL; the volume holds the blobs only. The
            # first replica to start initialises the escrow (the entrypoint).
            - name: POINTMARK_DATABASE
              valueFrom:
                secretKeyRef:
                  name: pointmark-db-app
                  key: uri
