# Sharded `shapecomplete-train dataset`: an Indexed Job of N pods; pod I makes shard
# I/N (every N-th planned model from the I-th) into /work/shards/dataset/I on the
# shared volume. N is `completions` and must equal SHARD_COUNT; `parallelism` is how
# many pods run at once (P <= N). Then run merge-dataset.yaml. The trainer is not in
# the service image: `shapecomplete-train` is an image with that binary (built with
# `--features train`; deploy/README.md, "Sharded builds").
apiVersion: batch/v1
kind: Job
metadata:
  name: shapecomplete-dataset
  labels:
    app.kubernetes.io/name: shapecomplete
    app.kubernetes.io/component: dataset
spec:
  completionMode: Indexed
  completions: 8
  parallelism: 4
  backoffLimit: 6
  ttlSecondsAfterFinished: 86400
  template:
    metadata:
      labels:
        app.kubernetes.io/name: shapecomplete
        app.kubernetes.io/component: dataset
    spec:
      restartPolicy: Never
      automountServiceAccountToken: false
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: dataset
          image: shapecomplete-train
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
            - dataset
            - --train-per-class
            - "1000"
            - --test-per-class
            - "100"
            - --trajectories
            - "6"
            - --seed
            - "1"
            - --shard
            - $(SHARD_INDEX)/$(SHARD_COUNT)
            - --out
            - /work/shards/dataset/$(SHARD_INDEX)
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
