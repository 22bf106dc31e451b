# The follow-up of build-db.yaml: `shapecomplete merge-db` joins the N shards into
# /work/database, the same bytes a single `build-db` with the same arguments writes.
# Start it once the Indexed Job has completed
#   kubectl wait --for=condition=complete job/shapecomplete-build-db --timeout=24h
# (a merge started early refuses the incomplete set: "shard I/N is missing"). The
# shard list must name all N folders of build-db.yaml.
apiVersion: batch/v1
kind: Job
metadata:
  name: shapecomplete-merge-db
  labels:
    app.kubernetes.io/name: shapecomplete
    app.kubernetes.io/component: merge-db
spec:
  completions: 1
  parallelism: 1
  backoffLimit: 1
  ttlSecondsAfterFinished: 86400
  template:
    metadata:
      labels:
        app.kubernetes.io/name: shapecomplete
        app.kubernetes.io/component: merge-db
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
        - name: merge-db
          image: shapecomplete
          imagePullPolicy: IfNotPresent
          args:
            - merge-db
            - --out
            - /work/database
            - /work/shards/db/0
            - /work/shards/db/1
            - /work/shards/db/2
            - /work/shards/db/3
            - /work/shards/db/4
            - /work/shards/db/5
            - /work/shards/db/6
            - /work/shards/db/7
          # The merge copies stored blobs (no distance fields are computed): I/O bound.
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
