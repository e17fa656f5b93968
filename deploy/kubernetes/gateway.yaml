# The gateway: tapa/plan for Zenoh clients, the HTTP API and web page on port 8080, the SQLite history
# on a PersistentVolumeClaim. One replica (SQLite has one writer): Recreate, so an old pod lets go of
# the volume before a new one opens it; unfinished requests are marked interrupted at start-up.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: gateway-data
  namespace: tapa
  labels: {app.kubernetes.io/name: gateway, app.kubernetes.io/part-of: tapa}
spec:
  accessModes: [ReadWriteOnce]
  resources:
    requests: {storage: 1Gi}
---
apiVersion: v1
kind: Service
metadata:
  name: gateway
  namespace: tapa
  labels: {app.kubernetes.io/name: gateway, app.kubernetes.io/part-of: tapa}
spec:
  selector: {app.kubernetes.io/name: gateway}
  ports:
    - name: http
      port: 8080
      targetPort: http
      protocol: TCP
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: gateway
  namespace: tapa
  labels: {app.kubernetes.io/name: gateway, app.kubernetes.io/part-of: tapa}
spec:
  replicas: 1
  strategy: {type: Recreate}
  selector:
    matchLabels: {app.kubernetes.io/name: gateway}
  template:
    metadata:
      labels: {app.kubernetes.io/name: gateway, app.kubernetes.io/part-of: tapa}
    spec:
      containers:
        - name: gateway
          image: tapa-gateway:latest
          imagePullPolicy: IfNotPresent
          command: [tapa-gateway, serve]
          env:
            - {name: TAPA_BUS_CONNECT, value: "tcp/router:7447"}
            - {name: TAPA_BUS_CONNECT_TIMEOUT_S, value: "120"}
            # Its own login only (tapa_shared.acl): it may serve its endpoints and call what it declares.
            - {name: TAPA_BUS_USER, value: gateway}
            - name: TAPA_BUS_PASSWORD
              valueFrom:
                secretKeyRef: {name: tapa-passwords, key: gateway}
            - name: TAPA_GATEWAY_INSTANCE
              valueFrom:
                fieldRef: {fieldPath: metadata.name}
            - {name: TAPA_GATEWAY_HTTP_HOST, value: 0.0.0.0}
            - {name: TAPA_GATEWAY_HTTP_PORT, value: "8080"}
            - {name: TAPA_GATEWAY_DB_PATH, value: /data/gateway.sqlite3}
            # Every /v1 route then needs "Authorization: Bearer <token>" (the web page asks for it).
            - name: TAPA_GATEWAY_API_TOKEN
              valueFrom:
                secretKeyRef: {name: tapa-passwords, key: api-token}
          ports:
            - name: http
              containerPort: 8080
          startupProbe:
            httpGet: {path: /healthz, port: http}
            periodSeconds: 5
            failureThreshold: 24
          readinessProbe:
            httpGet: {path: /healthz, port: http}
            periodSeconds: 10
          livenessProbe:
            httpGet: {path: /healthz, port: http}
            periodSeconds: 20
            timeoutSeconds: 5
            failureThreshold: 3
          resources:
            requests: {cpu: 250m, memory: 512Mi}
            limits: {memory: 1Gi}
          volumeMounts:
            - name: data
              mountPath: /data
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: gateway-data
