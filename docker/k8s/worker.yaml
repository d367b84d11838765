# A pool of vbi workers; scale it with `kubectl scale deployment/vbi-worker --replicas=N`.
# Each pod pulls batches from the server's Service with the worker token of the Secret
# vbi-tokens, and gives its batches back on SIGTERM (rollouts and scale-downs lose no work).
apiVersion: apps/v1
kind: Deployment
metadata:
  name: vbi-worker
  labels:
    app.kubernetes.io/name: vbi-worker
spec:
  replicas: 4
  selector:
    matchLabels:
      app.kubernetes.io/name: vbi-worker
  template:
    metadata:
      labels:
        app.kubernetes.io/name: vbi-worker
    spec:
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
      terminationGracePeriodSeconds: 60
      containers:
        - name: worker
          image: vbi:latest
          command: ["vbi-worker"]
          args: ["run"]
          env:
            - name: VBI_SERVER
              value: http://vbi-server:8080
            - name: VBI_WORKER_TOKEN
              valueFrom:
                secretKeyRef:
                  name: vbi-tokens
                  key: worker-token
            - name: VBI_WORKER_THREADS
              valueFrom:
                resourceFieldRef:
                  resource: limits.cpu
          resources:
            requests:
              cpu: "2"
              memory: 512Mi
            limits:
              cpu: "2"
              memory: 1Gi
