# Voluntary disruptions (node drains, cluster upgrades) take one replica at a time; each one
# drains (SIGTERM) and its robots move to the others.
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: morphd
spec:
  maxUnavailable: 1
  selector:
    matchLabels: {}
