# Where every shard of a campaign writes, and the merge reads: a volume
# that many pods on many nodes mount at once (NFS, CephFS, EFS, Filestore…).
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: saa-results
  labels:
    app.kubernetes.io/name: saa-hil
spec:
  accessModes: ["ReadWriteMany"]
  resources:
    requests:
      storage: 20Gi
