# The checker's own test: deploy/k8s with four invariants broken on purpose (ctest
# deploy.k8s_check_catches_breakage expects each one named).
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - ../../../deploy/k8s
patches:
  - target: {kind: Deployment, name: morphd}
    patch: |-
      - op: replace
        path: /spec/template/spec/containers/0/readinessProbe/httpGet/path
        value: /ready
      - op: replace
        path: /spec/template/spec/containers/0/ports/1/containerPort
        value: 7811
  - target: {kind: Service, name: morphd}
    patch: |-
      - op: remove
        path: /spec/clusterIP
      - op: remove
        path: /spec/ports/1
