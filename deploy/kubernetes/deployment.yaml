# shapecomplete server pods. The image carries the binary, the models and the default
# shape database (read-only, memory-mapped), so the root filesystem can be read-only
# and every replica serves identical shapes. The service writes nothing to disk.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: shapecomplete
  labels:
    app.kubernetes.io/name: shapecomplete
    app.kubernetes.io/component: server
spec:
  # No `replicas`: the HorizontalPodAutoscaler (hpa.yaml) owns the count, and a fixed
  # value here would reset it on every apply.
  revisionHistoryLimit: 5
  selector:
    matchLabels:
      app.kubernetes.io/name: shapecomplete
      app.kubernetes.io/component: server
  strategy:
    type: RollingUpdate
    rollingUpdate:
      maxSurge: 1
      maxUnavailable: 0
  template:
    metadata:
      labels:
        app.kubernetes.io/name: shapecomplete
        app.kubernetes.io/component: server
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "8080"
        prometheus.io/path: "/metrics"
    spec:
      automountServiceAccountToken: false
      # Shutdown timeline after the pod is marked for deletion:
      #   0 s   preStop sleeps 5 s while the endpoint controllers and proxies take the
      #         pod out of the Service (readiness alone would take periodSeconds x
      #         failureThreshold to notice);
      #   5 s   SIGTERM: the server stops accepting, reports not-ready, drains
      #         in-flight requests for at most SHAPECOMPLETE_SHUTDOWN_GRACE_SECS (30);
      #   35 s  at the latest the server exits 0;
      #   45 s  the kubelet would SIGKILL (10 s of margin).
      terminationGracePeriodSeconds: 45
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      topologySpreadConstraints:
        - maxSkew: 1
          topologyKey: kubernetes.io/hostname
          whenUnsatisfiable: ScheduleAnyway
          labelSelector:
            matchLabels:
              app.kubernetes.io/name: shapecomplete
              app.kubernetes.io/component: server
      containers:
        - name: shapecomplete
          image: shapecomplete
          imagePullPolicy: IfNotPresent
          args: ["serve"]
          ports:
            - name: http
              containerPort: 8080
              protocol: TCP
          envFrom:
            - configMapRef:
                name: shapecomplete
          # Memory: peak RSS measured 361 MiB at 2 running + 4 queued 128^3 completions
          # (deploy/README.md, "Resources"); the limit leaves room for large JSON bodies
          # (32 MiB, 64 depth frames). CPU request == limit: the server's default thread
          # counts follow the CPU limit (Rust reads the cgroup quota), and HPA
          # utilisation is measured against the request.
          resources:
            requests:
              cpu: "2"
              memory: 1Gi
            limits:
              cpu: "2"
              memory: 2Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            privileged: false
            capabilities:
              drop: ["ALL"]
          # The port is open at once; /v2/health/ready turns 200 once the models and
          # the database are loaded (seconds with the database in the image; ~20 s
          # more when a first start has to build it on an empty volume). The startup
          # probe allows 5 minutes, then the liveness and readiness probes take over.
          startupProbe:
            httpGet:
              path: /v2/health/ready
              port: http
            periodSeconds: 2
            timeoutSeconds: 2
            failureThreshold: 150
          readinessProbe:
            httpGet:
              path: /v2/health/ready
              port: http
            periodSeconds: 5
            timeoutSeconds: 2
            successThreshold: 1
            failureThreshold: 2
          livenessProbe:
            httpGet:
              path: /v2/health/live
              port: http
            periodSeconds: 10
            timeoutSeconds: 3
            failureThreshold: 3
          lifecycle:
            preStop:
              exec:
                command: ["sleep", "5"]
