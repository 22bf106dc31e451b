# Sharded `shapecomplete build-db`: an Indexed Job of N pods; pod I builds shard I/N
# (every N-th planned shape from the I-th) into /work/shards/db/I on the shared volume.
# N is `completions` and must equal SHARD_COUNT; `parallelism` is how many pods run at
# once (P <= N). Then run merge-db.yaml. Every shard must see the same arguments, the
# same models (the image) and the same library: merge-db refuses shards that differ.
apiVersion: batch/v1
kind: Job
metadata:
  name: shapecomplete-build-db
  labels:
    app.kubernetes.io/name: shapecomplete
    app.kubernetes.io/component: build-db
spec:
  completionMode: Indexed
  completions: 8
  parallelism: 4
  # A failed pod is retried with the same index (its shard restarts from scratch and
  # replaces a half-written one: shard.json is written last).
  backoffLimit: 6
  ttlSecondsAfterFinished: 86400
  template:
    metadata:
      labels:
        app.kubernetes.io/name: shapecomplete
        app.kubernetes.io/component: build-db
    spec:
      restartPolicy: Never
      automountServiceAccountToken: false
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        # The shard folders on the volume are written as this group.
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: build-db
          image: shapecomplete
          imagePullPolicy: IfNotPresent
          env:
            # The pod's completion index (0..N-1), the value the Job controller also
            # puts in JOB_COMPLETION_INDEX; `--shard` is 0-based like it.
            - name: SHARD_INDEX
              valueFrom:
                fieldRef:
                  fieldPath: metadata.annotations['batch.kubernetes.io/job-completion-index']
            - name: SHARD_COUNT
              value: "8"
          args:
            - build-db
            - --models
            - /opt/shapecomplete/models
            # A mesh library copied onto the volume (<class>/<model>.obj, or ShapeNet's
            # layout); leave these two lines out for procedural shapes.
            - --mesh-library
            - /work/library
            - --per-class
            - "100000"
            - --seed
            - "1"
            - --shard
            - $(SHARD_INDEX)/$(SHARD_COUNT)
            - --out
            - /work/shards/db/$(SHARD_INDEX)
          # Shapes are built in parallel on every core of the CPU limit (rayon follows
          # the cgroup quota); ~75 MiB peak RSS for the default database's build.
          resources:
            requests:
              cpu: "4"
              memory: 1Gi
            limits:
              cpu: "4"
              memory: 2Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            privileged: false
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: work
              mountPath: /work
      volumes:
        - name: work
          persistentVolumeClaim:
            claimName: shapecomplete-build
