# The follow-up of dataset.yaml: `shapecomplete-train merge-datasets --shards` joins
# the N shards into /work/dataset (hard links on the same volume): the same
# manifest.json and files as a single `dataset` build with the same arguments. Start
# it once the Indexed Job has completed
#   kubectl wait --for=condition=complete job/shapecomplete-dataset --timeout=24h
# (/work/dataset must not exist or be empty). The --from list must name all N folders
# of dataset.yaml.
apiVersion: batch/v1
kind: Job
metadata:
  name: shapecomplete-merge-dataset
  labels:
    app.kubernetes.io/name: shapecomplete
    app.kubernetes.io/component: merge-dataset
spec:
  completions: 1
  parallelism: 1
  backoffLimit: 1
  ttlSecondsAfterFinished: 86400
  template:
    metadata:
      labels:
        app.kubernetes.io/name: shapecomplete
        app.kubernetes.io/component: merge-dataset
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
        - name: merge-dataset
          image: shapecomplete-train
          imagePullPolicy: IfNotPresent
          args:
            - merge-datasets
            - --shards
            - --out
            - /work/dataset
            - --from
            - /work/shards/dataset/0
            - --from
            - /work/shards/dataset/1
            - --from
            - /work/shards/dataset/2
            - --from
            - /work/shards/dataset/3
            - --from
            - /work/shards/dataset/4
            - --from
            - /work/shards/dataset/5
            - --from
            - /work/shards/dataset/6
            - --from
            - /work/shards/dataset/7
          resources:
            requests:
              cpu: "1"
              memory: 512Mi
            limits:
              cpu: "1"
              memory: 1Gi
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
