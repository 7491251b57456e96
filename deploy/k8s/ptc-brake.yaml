# ptc-brake on Kubernetes: the replicas (Deployment), their load-balanced address (Service) and
# the autoscaler (HorizontalPodAutoscaler). Redis: redis.yaml. See docs/deploy.md.
# tests/deploy.rs checks this file against config/default.toml, the Dockerfile and the routes.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: ptc-brake
  labels:
    app: ptc-brake
spec:
  replicas: 2
  selector:
    matchLabels:
      app: ptc-brake
  template:
    metadata:
      labels:
        app: ptc-brake
    spec:
      # Above server.shutdown_grace_s (30 s): SIGTERM drains in-flight requests first.
      terminationGracePeriodSeconds: 40
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
      containers:
        - name: ptc-brake
          image: ptc-brake:latest
          args: ["serve"]
          ports:
            - name: http
              containerPort: 8080
          env:
            - name: PTC_BRAKE__SERVER__BIND
              value: "0.0.0.0:8080"
            # As many simulation and HTTP threads as the CPUs requested.
            - name: PTC_BRAKE__POOL__THREADS
              value: "2"
            - name: PTC_BRAKE__SERVER__HTTP_THREADS
              value: "2"
            - name: PTC_BRAKE__CACHE__REDIS_URL
              value: "redis://ptc-brake-redis:6379/0"
            - name: PTC_BRAKE__CACHE__REDIS_TIMEOUT_MS
              value: "100"
            - name: PTC_BRAKE__TELEMETRY__FORMAT
              value: "json"
          resources:
            requests:
              cpu: "2"
              memory: 768Mi
            # The default local cache bound (256 MiB) settles near 1.65 x that in resident memory;
            # with answers held for slow readers (64 MiB) and two being built (about 125 MB each
            # at most), 748 MB at worst (docs/deploy.md, "Memory").
            limits:
              memory: 768Mi
          # Not ready while draining: the Service then sends new requests elsewhere. A busy pool
          # (its requests answer 503 at once) and a Redis outage do not make a replica unready.
          readinessProbe:
            httpGet:
              path: /readyz
              port: http
            periodSeconds: 5
            timeoutSeconds: 2
            failureThreshold: 1
            successThreshold: 1
          # Only the process itself: a busy replica is still alive.
          livenessProbe:
            httpGet:
              path: /healthz
              port: http
            initialDelaySeconds: 5
            periodSeconds: 10
            timeoutSeconds: 3
            failureThreshold: 3
---
apiVersion: v1
kind: Service
metadata:
  name: ptc-brake
spec:
  selector:
    app: ptc-brake
  ports:
    - name: http
      port: 80
      targetPort: http
---
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: ptc-brake
spec:
  scaleTargetRef:
    apiVersion: apps/v1
    kind: Deployment
    name: ptc-brake
  minReplicas: 2
  maxReplicas: 10
  metrics:
    # Simulations are CPU-bound: scale on CPU.
    - type: Resource
      resource:
        name: cpu
        target:
          type: Utilization
          averageUtilization: 70
