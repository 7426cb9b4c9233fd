# The escrow: SQLite database (WAL mode), blobs of the original clouds and
# eigenvector caches. Needs block storage with POSIX locking (ReadWriteOnce);
# SQLite over NFS or other network file systems risks corruption.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: pointmark-data
  labels:
    app.kubernetes.io/name: pointmark
spec:
  accessModes: ["ReadWriteOnce"]
  resources:
    requests:
      storage: 50Gi
  # storageClassName: fast-ssd
