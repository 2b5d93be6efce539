# morphd policy servers on Kubernetes: `kubectl kustomize deploy/k8s` renders, `kubectl apply -k
# deploy/k8s` applies. Fill secret.yaml first (it holds placeholders); deploy/README.md says how.
# tests/deploy/check_k8s.py checks the rendered manifests (ctest deploy.k8s_render).
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
labels:
  - pairs:
      app.kubernetes.io/name: morphd
      app.kubernetes.io/component: policy-server
    includeSelectors: true
resources:
  - deployment.yaml
  - service.yaml
  - secret.yaml
  - pdb.yaml
  - hpa.yaml
# The server's config (server/configs/default.txtpb style) and the robots' allow list. The
# generated name carries a hash of the content, so a config change rolls the Deployment.
configMapGenerator:
  - name: morphd-config
    files:
      - server.txtpb
      - allow_list.txtpb
