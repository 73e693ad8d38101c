# `saa-sim serve` on a cluster: one replica (jobs live in its data volume),
# the token from a Secret, probes on /health, SIGTERM with time to write the
# running job's files.
#
#   kubectl create secret generic saa-sim-token --from-literal=token=$(openssl rand -hex 16)
#   kubectl apply -f docker/k8s/server.yaml
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: saa-serve-data
  labels:
    app.kubernetes.io/name: saa-hil
    app.kubernetes.io/component: server
spec:
  accessModes: ["ReadWriteOnce"]
  resources:
    requests:
      storage: 20Gi
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: saa-sim-server
  labels:
    app.kubernetes.io/name: saa-hil
    app.kubernetes.io/component: server
spec:
  replicas: 1
  strategy:
    type: Recreate
  selector:
    matchLabels:
      app.kubernetes.io/name: saa-hil
      app.kubernetes.io/component: server
  template:
    metadata:
      labels:
        app.kubernetes.io/name: saa-hil
        app.kubernetes.io/component: server
    spec:
      terminationGracePeriodSeconds: 60
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        fsGroup: 10001
      containers:
        - name: server
          image: saa-hil:latest
          imagePullPolicy: IfNotPresent
          args: ["serve", "--listen", "0.0.0.0:8080", "--data", "/data/serve", "--root", "/opt/saa-hil", "--workers", "2"]
          env:
            - name: SAA_SIM_TOKEN
              valueFrom:
                secretKeyRef:
                  name: saa-sim-token
                  key: token
          ports:
            - name: http
              containerPort: 8080
          readinessProbe:
            httpGet:
              path: /health
              port: http
            periodSeconds: 5
          livenessProbe:
            httpGet:
              path: /health
              port: http
            periodSeconds: 20
            failureThreshold: 6
          resources:
            requests:
              cpu: "2"
              memory: 2Gi
            limits:
              memory: 8Gi
          volumeMounts:
            - name: data
              mountPath: /data
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: saa-serve-data
---
apiVersion: v1
kind: Service
metadata:
  name: saa-sim-server
  labels:
    app.kubernetes.io/name: saa-hil
    app.kubernetes.io/component: server
spec:
  selector:
    app.kubernetes.io/name: saa-hil
    app.kubernetes.io/component: server
  ports:
    - name: http
      port: 8080
      targetPort: http
