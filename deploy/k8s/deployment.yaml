apiVersion: apps/v1
kind: Deployment
metadata:
  name: morphd
spec:
  replicas: 3
  # Rolling upgrade: one new replica comes up and turns ready before an old one is drained, so
  # the fleet never has fewer ready replicas than `replicas`.
  strategy:
    type: RollingUpdate
    rollingUpdate:
      maxSurge: 1
      maxUnavailable: 0
  selector:
    matchLabels: {}
  template:
    metadata:
      annotations:
        # Prometheus scrape (the annotation-based kubernetes_sd job); the port is metrics_port.
        prometheus.io/scrape: "true"
        prometheus.io/port: "7802"
        prometheus.io/path: "/metrics"
    spec:
      # SIGTERM drains (drain_timeout_ms 5 s in server.txtpb), then up to 1.5 s of goodbyes:
      # the grace period must be longer, or the kubelet's SIGKILL cuts the drain short.
      terminationGracePeriodSeconds: 15
      # One replica per node where possible: a node lost takes one replica.
      topologySpreadConstraints:
        - maxSkew: 1
          topologyKey: kubernetes.io/hostname
          whenUnsatisfiable: ScheduleAnyway
          labelSelector:
            matchLabels:
              app.kubernetes.io/name: morphd
      # Robots send UDP to the address they opened the session with, so they must reach the pod's
      # IP: a flat, routable pod network, or `hostNetwork: true` (then one replica per node and
      # the ports are the node's).
      securityContext:
        runAsNonRoot: true
        runAsUser: 65532
        runAsGroup: 65532
      containers:
        - name: morphd
          image: morphd-server:latest   # deploy/Containerfile
          imagePullPolicy: IfNotPresent
          args: ["--config", "/etc/morphd/server.txtpb"]   # morphd-server (deploy/Containerfile)
          ports:
            - name: control
              containerPort: 7800
              protocol: TCP
            - name: data
              containerPort: 7801
              protocol: UDP
            - name: metrics
              containerPort: 7802
              protocol: TCP
          # CPU pinning: requests == limits with whole CPUs makes the pod Guaranteed; on nodes
          # whose kubelet runs `--cpu-manager-policy=static` (and, better,
          # `--topology-manager-policy=single-numa-node` and `--reserved-cpus` for the system),
          # it then gets 2 exclusive cores: the two scheduler shards (server.txtpb shards: 2,
          # one batch each) and the network thread share them. No CPU limit below a whole core: CFS throttling in a
          # 100 ms period turns into missed 8 ms deadlines. Memory: the model and the batch are
          # a few MB; 512 Mi leaves room for 256 sessions.
          resources:
            requests:
              cpu: "2"
              memory: 512Mi
            limits:
              cpu: "2"
              memory: 512Mi
          # Liveness: the scheduler thread stamps a beat every 100 ms; 503 when it is stuck.
          livenessProbe:
            httpGet:
              path: /healthz
              port: metrics
            initialDelaySeconds: 5
            periodSeconds: 5
            timeoutSeconds: 2
            failureThreshold: 3
          # Readiness: model loaded, scheduler running, not draining. A draining pod leaves the
          # headless Service's DNS answer at once, so new robots go to the other replicas.
          readinessProbe:
            httpGet:
              path: /readyz
              port: metrics
            periodSeconds: 2
            timeoutSeconds: 1
            failureThreshold: 1
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: config
              mountPath: /etc/morphd/server.txtpb
              subPath: server.txtpb
              readOnly: true
            - name: config
              mountPath: /etc/morphd/allow_list.txtpb
              subPath: allow_list.txtpb
              readOnly: true
            - name: tls
              mountPath: /etc/morphd/tls
              readOnly: true
      volumes:
        - name: config
          configMap:
            name: morphd-config
        - name: tls
          secret:
            secretName: morphd-tls
            defaultMode: 0440
