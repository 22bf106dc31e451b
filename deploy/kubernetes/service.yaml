# One port serves HTTP/1.1, h2c and gRPC. Two Service ports point at it so that
# ingress controllers / meshes pick the right protocol: `http` (HTTP/1.1 + h2c) and
# `grpc` (HTTP/2 cleartext).
apiVersion: v1
kind: Service
metadata:
  name: shapecomplete
  labels:
    app.kubernetes.io/name: shapecomplete
    app.kubernetes.io/component: server
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: shapecomplete
    app.kubernetes.io/component: server
  ports:
    - name: http
      port: 8080
      targetPort: http
      protocol: TCP
      appProtocol: http
    - name: grpc
      port: 9090
      targetPort: http
      protocol: TCP
      appProtocol: kubernetes.io/h2c
