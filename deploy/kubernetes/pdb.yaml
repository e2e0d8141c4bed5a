apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: srm-trajectory
spec:
  minAvailable: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: srm-trajectory
