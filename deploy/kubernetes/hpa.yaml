# Completions are CPU-bound and stateless, so CPU utilisation (relative to the
# container's CPU request) is the scaling signal. Scale up fast, scale down slowly:
# a new pod is ready within seconds (the database is in the image), but a drained pod
# takes up to terminationGracePeriodSeconds to leave.
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: shapecomplete
  labels:
    app.kubernetes.io/name: shapecomplete
    app.kubernetes.io/component: server
spec:
  scaleTargetRef:
    apiVersion: apps/v1
    kind: Deployment
    name: shapecomplete
  minReplicas: 2
  maxReplicas: 10
  metrics:
    - type: Resource
      resource:
        name: cpu
        target:
          type: Utilization
          averageUtilization: 70
  behavior:
    scaleUp:
      stabilizationWindowSeconds: 0
      policies:
        - type: Percent
          value: 100
          periodSeconds: 30
        - type: Pods
          value: 2
          periodSeconds: 30
      selectPolicy: Max
    scaleDown:
      stabilizationWindowSeconds: 300
      policies:
        - type: Pods
          value: 1
          periodSeconds: 60
