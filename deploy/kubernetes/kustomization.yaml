# srm-trajectory on Kubernetes: the base (plain YAML, `kubectl apply -k deploy/kubernetes`).
# See docs/deploy.md for sizing, autoscaling and rollouts.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
labels:
  - pairs:
      app.kubernetes.io/name: srm-trajectory
      app.kubernetes.io/part-of: srm-trajectory
    includeSelectors: false
resources:
  - deployment.yaml
  - service.yaml
  - hpa.yaml
  - pdb.yaml
images:
  - name: srm-trajectory
    newTag: latest
