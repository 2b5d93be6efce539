# EXAMPLE: scale on the server's own load, sessions per replica (the gauge morphd_sessions on
# /metrics). Needs a custom-metrics adapter; with prometheus-adapter, a rule like
#   - seriesQuery: 'morphd_sessions{namespace!="",pod!=""}'
#     resources: {overrides: {namespace: {resource: namespace}, pod: {resource: pod}}}
#     metricsQuery: 'avg_over_time(<<.Series>>{<<.LabelMatchers>>}[1m])'
# The target is a share of one replica's measured capacity (deploy/README.md, "Sizing"):
# 24 = 80 % of the 30 robots of 60-step DDPM a 2-core replica served on an idle machine; for
# 10-step DDIM it can be 4x that. Scaling down drains a replica, which moves its robots, so it
# is slowed down (one pod per 5 minutes).
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: morphd
spec:
  scaleTargetRef:
    apiVersion: apps/v1
    kind: Deployment
    name: morphd
  minReplicas: 3
  maxReplicas: 12
  metrics:
    - type: Pods
      pods:
        metric:
          name: morphd_sessions
        target:
          type: AverageValue
          averageValue: "24"
  behavior:
    scaleDown:
      stabilizationWindowSeconds: 300
      policies:
        - type: Pods
          value: 1
          periodSeconds: 300
