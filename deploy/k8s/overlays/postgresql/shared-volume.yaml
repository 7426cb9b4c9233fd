# The blob directory, mounted by every replica at once. Needs `flock` across
# clients (blob commits and GC exclude each other through blobs/GC.lock):
# NFSv4, CephFS and most ReadWriteMany CSI drivers do; an NFS mount with
# `nolock` does not.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: pointmark-data
spec:
  accessModes: ["ReadWriteMany"]
  # storageClassName: nfs-client
