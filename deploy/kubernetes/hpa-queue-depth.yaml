# A variant of hpa.yaml (not in the base): scale on the service's own queue depth, the
# Prometheus gauge srm_pool_queue_depth exposed as a Pods metric by a metrics adapter (for
# example prometheus-adapter with a rule mapping srm_pool_queue_depth to the pod). One
# queued request per pod on average adds pods before the service answers 503.
# Use it instead of hpa.yaml: `kubectl apply -f deploy/kubernetes/hpa-queue-depth.yaml`.
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: srm-trajectory
spec:
  scaleTargetRef:
    apiVersion: apps/v1
    kind: Deployment
    name: srm-trajectory
  minReplicas: 2
  maxReplicas: 10
  metrics:
    - type: Pods
      pods:
        metric:
          name: srm_pool_queue_depth
        target:
          type: AverageValue
          averageValue: "1"
    - type: Resource
      resource:
        name: cpu
        target:
          type: Utilization
          averageUtilization: 80
  behavior:
    scaleDown:
      stabilizationWindowSeconds: 300
      policies:
        - type: Pods
          value: 1
          periodSeconds: 120
