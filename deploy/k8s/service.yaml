# Headless: no virtual IP, DNS returns the IP of every ready replica (a draining one is not
# ready, so it drops out). Robots resolve morphd.<namespace>.svc and open sessions on the
# replicas they get; the data plane goes to the same pod.
apiVersion: v1
kind: Service
metadata:
  name: morphd
spec:
  clusterIP: None
  publishNotReadyAddresses: false
  selector: {}
  ports:
    - name: control
      port: 7800
      targetPort: control
      protocol: TCP
    - name: data
      port: 7801
      targetPort: data
      protocol: UDP
