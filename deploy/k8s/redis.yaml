# The Redis the ptc-brake replicas share as their second-level cache (docs/deploy.md).
# A cache, not a store: no persistence, one replica; if it restarts, the replicas run on their
# local caches meanwhile and refill it.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: ptc-brake-redis
  labels:
    app: ptc-brake-redis
spec:
  replicas: 1
  selector:
    matchLabels:
      app: ptc-brake-redis
  template:
    metadata:
      labels:
        app: ptc-brake-redis
    spec:
      containers:
        - name: redis
          image: redis:7-bookworm
          args: ["--save", "", "--appendonly", "no", "--maxmemory", "512mb", "--maxmemory-policy", "allkeys-lru"]
          ports:
            - name: redis
              containerPort: 6379
          resources:
            requests:
              cpu: 250m
              memory: 640Mi
            limits:
              memory: 640Mi
          readinessProbe:
            exec:
              command: ["redis-cli", "ping"]
            periodSeconds: 5
          livenessProbe:
            tcpSocket:
              port: redis
            periodSeconds: 10
---
apiVersion: v1
kind: Service
metadata:
  name: ptc-brake-redis
spec:
  selector:
    app: ptc-brake-redis
  ports:
    - name: redis
      port: 6379
      targetPort: redis
