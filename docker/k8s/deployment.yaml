# Plateau replicas sharing one PostgreSQL job store (docs/DEPLOY.md). The image is
# docker/Dockerfile's; its DSN comes from the Secret "plateau-store" (key "dsn"), made with
#   kubectl create secret generic plateau-store --from-literal=dsn=postgresql://USER:PASS@HOST:5432/plateau
apiVersion: apps/v1
kind: Deployment
metadata:
  name: plateau
  labels:
    app.kubernetes.io/name: plateau
spec:
  replicas: 2
  selector:
    matchLabels:
      app.kubernetes.io/name: plateau
  strategy:
    type: RollingUpdate
    rollingUpdate:
      maxSurge: 1
      maxUnavailable: 0
  template:
    metadata:
      labels:
        app.kubernetes.io/name: plateau
    spec:
      # The drain: preStop waits while the endpoint is removed from the Service, then SIGTERM
      # starts plateau's own drain (--drain-timeout 45: sessions told to reconnect, running jobs
      # finish or are released to another replica). 5 + 45 + 10 s of margin.
      terminationGracePeriodSeconds: 60
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        fsGroup: 10001
      containers:
        - name: plateau
          image: plateau:latest
          imagePullPolicy: IfNotPresent
          args:
            - serve
            - --host
            - 0.0.0.0
            - --port
            - "8080"
            - --ws-port
            - "8081"
            - --data
            - /var/lib/plateau
            - --store
            - $(PLATEAU_STORE)
            - --public-url
            - $(PLATEAU_PUBLIC_URL)
            - --workers
            - "1"
            - --drain-timeout
            - "45"
            - --job-lease
            - "30"
          env:
            - name: PLATEAU_STORE
              valueFrom:
                secretKeyRef:
                  name: plateau-store
                  key: dsn
            - name: PLATEAU_PUBLIC_URL
              value: https://plateau.example.org
            - name: OMP_NUM_THREADS
              value: "2"
          ports:
            - name: http
              containerPort: 8080
            - name: ws
              containerPort: 8081
          # Ready while /healthz is 200: it answers 503 while draining, so no new requests.
          readinessProbe:
            httpGet:
              path: /healthz
              port: http
            periodSeconds: 5
            failureThreshold: 1
          # Alive while HTTP answers at all (a drain keeps answering, with 503 on /healthz).
          livenessProbe:
            httpGet:
              path: /api/v1/config
              port: http
            initialDelaySeconds: 10
            periodSeconds: 20
            failureThreshold: 3
          startupProbe:
            httpGet:
              path: /api/v1/config
              port: http
            periodSeconds: 2
            failureThreshold: 60
          lifecycle:
            preStop:
              exec:
                command: ["/bin/sleep", "5"]
          resources:
            requests:
              cpu: "1"
              memory: 1Gi
            limits:
              cpu: "2"
              memory: 4Gi
          volumeMounts:
            - name: cache
              mountPath: /var/lib/plateau
      volumes:
        # With a PostgreSQL store the data directory only caches result conversions.
        - name: cache
          emptyDir:
            sizeLimit: 2Gi
