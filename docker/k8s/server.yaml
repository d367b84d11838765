# The vbi server: one replica (a single SQLite writer) with its database on a volume claim, and
# the Service the workers and clients reach it by (http://vbi-server:8080). Both tokens come
# from the Secret vbi-tokens:
#   kubectl create secret generic vbi-tokens \
#     --from-literal=client-token="$(openssl rand -hex 32)" \
#     --from-literal=worker-token="$(openssl rand -hex 32)"
apiVersion: v1
kind: Service
metadata:
  name: vbi-server
  labels:
    app.kubernetes.io/name: vbi-server
spec:
  selector:
    app.kubernetes.io/name: vbi-server
  ports:
    - name: http
      port: 8080
      targetPort: http
---
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: vbi-server
  labels:
    app.kubernetes.io/name: vbi-server
spec:
  serviceName: vbi-server
  replicas: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: vbi-server
  template:
    metadata:
      labels:
        app.kubernetes.io/name: vbi-server
    spec:
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
      terminationGracePeriodSeconds: 30
      containers:
        - name: server
          image: vbi:latest
          env:
            - name: VBI_LISTEN
              value: "0.0.0.0:8080"
            - name: VBI_DATABASE
              value: /var/lib/vbi/data/vbi.sqlite
            - name: VBI_LOCAL_WORKERS
              value: "0"
            - name: VBI_CLIENT_TOKEN
              valueFrom:
                secretKeyRef:
                  name: vbi-tokens
                  key: client-token
            - name: VBI_WORKER_TOKEN
              valueFrom:
                secretKeyRef:
                  name: vbi-tokens
                  key: worker-token
          ports:
            - name: http
              containerPort: 8080
          readinessProbe:
            httpGet:
              path: /healthz
              port: http
            periodSeconds: 5
          livenessProbe:
            httpGet:
              path: /healthz
              port: http
            initialDelaySeconds: 5
            periodSeconds: 10
            failureThreshold: 3
          resources:
            requests:
              cpu: 500m
              memory: 256Mi
          volumeMounts:
            - name: data
              mountPath: /var/lib/vbi/data
  volumeClaimTemplates:
    - metadata:
        name: data
      spec:
        accessModes: ["ReadWriteOnce"]
        resources:
          requests:
            storage: 10Gi
