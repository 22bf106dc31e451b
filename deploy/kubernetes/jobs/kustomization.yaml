# The sharded builds (deploy/README.md, "Sharded builds"). Apply the volume and the
# Indexed Jobs first, the merge Jobs once those have completed:
#   kubectl apply -f deploy/kubernetes/jobs/pvc.yaml -f deploy/kubernetes/jobs/build-db.yaml
#   kubectl wait --for=condition=complete job/shapecomplete-build-db --timeout=24h
#   kubectl apply -f deploy/kubernetes/jobs/merge-db.yaml
# (`kubectl apply -k` applies all of them at once; the merges then fail until the
# shards are complete and are retried by re-applying them.)
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
labels:
  - pairs:
      app.kubernetes.io/part-of: shapecomplete
    includeSelectors: false
resources:
  - pvc.yaml
  - build-db.yaml
  - merge-db.yaml
  - dataset.yaml
  - merge-dataset.yaml
images:
  - name: shapecomplete
    newTag: 0.1.0
  - name: shapecomplete-train
    newTag: 0.1.0
