# kubectl apply -k deploy/kubernetes
# Set the image to the one you pushed, e.g.
#   kustomize edit set image shapecomplete=registry.example.com/shapecomplete:0.1.0
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
labels:
  - pairs:
      app.kubernetes.io/part-of: shapecomplete
    includeSelectors: false
resources:
  - configmap.yaml
  - deployment.yaml
  - service.yaml
  - hpa.yaml
  - pdb.yaml
images:
  - name: shapecomplete
    newTag: 0.1.0
