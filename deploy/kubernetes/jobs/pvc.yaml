# The shared volume of the sharded builds: the input mesh library (library/), every
# shard's output (shards/), and the merged results (database/, dataset/). All shard
# pods of an Indexed Job write to it at once, from any node: ReadWriteMany (NFS, CephFS,
# a cloud file share). The service can mount the same claim read-only for the merged
# database (deploy/README.md, "Sharded builds").
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: shapecomplete-build
  labels:
    app.kubernetes.io/name: shapecomplete
    app.kubernetes.io/component: build
spec:
  accessModes: ["ReadWriteMany"]
  # storageClassName: nfs-client
  resources:
    requests:
      # A 50k-mesh database is ~10 GiB (about 200 KiB per shape) once in the shards and
      # once merged (the merge copies); a dataset needs ~100 KiB per model at 32^3 with
      # 6 scans, plus 1 MiB per test model for its 128^3 target.
      storage: 64Gi
