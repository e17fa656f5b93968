# The Zenoh router: the only piece every other pod connects to (tcp/router:7447), with the
# user-password logins and the access control that tapa_shared.acl generates (Secret tapa-router).
apiVersion: v1
kind: Service
metadata:
  name: router
  namespace: tapa
  labels: {app.kubernetes.io/name: router, app.kubernetes.io/part-of: tapa}
spec:
  selector: {app.kubernetes.io/name: router}
  ports:
    - name: zenoh
      port: 7447
      targetPort: zenoh
      protocol: TCP
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: router
  namespace: tapa
  labels: {app.kubernetes.io/name: router, app.kubernetes.io/part-of: tapa}
spec:
  replicas: 1
  selector:
    matchLabels: {app.kubernetes.io/name: router}
  template:
    metadata:
      labels: {app.kubernetes.io/name: router, app.kubernetes.io/part-of: tapa}
    spec:
      containers:
        - name: router
          image: tapa-router:latest
          imagePullPolicy: IfNotPresent
          command:
            - tapa-router
            - --listen
            - tcp/0.0.0.0:7447
            - --acl
            - /etc/tapa/router/acl.json5
            - --credentials
            - /etc/tapa/router/router-credentials.txt
          ports:
            - name: zenoh
              containerPort: 7447
          readinessProbe:
            tcpSocket: {port: zenoh}
            periodSeconds: 5
          livenessProbe:
            tcpSocket: {port: zenoh}
            periodSeconds: 10
            failureThreshold: 3
          resources:
            requests: {cpu: 100m, memory: 128Mi}
            limits: {memory: 512Mi}
          volumeMounts:
            - name: auth
              mountPath: /etc/tapa/router
              readOnly: true
      volumes:
        - name: auth
          secret:
            secretName: tapa-router
            defaultMode: 0400
