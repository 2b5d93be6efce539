# PLACEHOLDERS: the server does not start with these (TLS load fails and says which file).
# Make the material with `morphd certs` (deploy/README.md, "Certificates"), on a machine that
# keeps the CA key offline:
#   morphd certs ca --dir pki
#   morphd certs issue --dir pki --name server --role server \
#       --san morphd.default.svc,morphd.default.svc.cluster.local,<addresses robots use>
#   kubectl create secret generic morphd-tls --dry-run=client -o yaml \
#       --from-file=ca.pem=pki/ca.pem --from-file=server.pem=pki/server.pem \
#       --from-file=server.key=pki/server.key --from-file=crl.pem=pki/crl.pem \
#       --from-file=fleet-secret=<(head -c 48 /dev/urandom | base64) > deploy/k8s/secret.yaml
# After `morphd certs revoke`, update crl.pem here and send the pods SIGHUP (or roll them).
apiVersion: v1
kind: Secret
metadata:
  name: morphd-tls
type: Opaque
stringData:
  ca.pem: "REPLACE: pki/ca.pem from `morphd certs ca --dir pki`"
  server.pem: "REPLACE: pki/server.pem from `morphd certs issue --dir pki --name server --role server --san ...`"
  server.key: "REPLACE: pki/server.key (the same command)"
  crl.pem: "REPLACE: pki/crl.pem (made by `morphd certs ca`, rewritten by `morphd certs revoke`)"
  # The fleet secret (at least 32 bytes, the same for every replica): session tokens any
  # replica verifies. The placeholder is too short on purpose: the server refuses to start.
  fleet-secret: "REPLACE"
