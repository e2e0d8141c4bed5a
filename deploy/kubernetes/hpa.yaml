# Scale on CPU: a pod is SRM_WORKERS busy cores when its workers solve. The variant on the
# service's own queue depth (srm_pool_queue_depth, through a Prometheus adapter) is
# docs/deploy.md's hpa-queue-depth example.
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
    - type: Resource
      resource:
        name: cpu
        target:
          type: Utilization
          averageUtilization: 70
  behavior:
    scaleDown:
      # a scale-down drains plans in flight for up to terminationGracePeriodSeconds
      stabilizationWindowSeconds: 300
      policies:
        - type: Pods
          value: 1
          periodSeconds: 120
