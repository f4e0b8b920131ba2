# More replicas when the solvers keep the CPU busy; the shared store lets any replica take jobs.
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: plateau
  labels:
    app.kubernetes.io/name: plateau
spec:
  scaleTargetRef:
    apiVersion: apps/v1
    kind: Deployment
    name: plateau
  minReplicas: 2
  maxReplicas: 8
  metrics:
    - type: Resource
      resource:
        name: cpu
        target:
          type: Utilization
          averageUtilization: 70
  behavior:
    scaleDown:
      stabilizationWindowSeconds: 300
