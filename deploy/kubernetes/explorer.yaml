# The explorer: standing points, views, detector dispatch, fusion. Serves tapa/explorer/explore.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: explorer
  namespace: tapa
  labels: {app.kubernetes.io/name: explorer, app.kubernetes.io/part-of: tapa}
spec:
  replicas: 1
  selector:
    matchLabels: {app.kubernetes.io/name: explorer}
  template:
    metadata:
      labels: {app.kubernetes.io/name: explorer, app.kubernetes.io/part-of: tapa}
    spec:
      containers:
        - name: explorer
          image: tapa-explorer:latest
          imagePullPolicy: IfNotPresent
          command: [tapa-explorer, serve]
          env:
            - {name: TAPA_BUS_CONNECT, value: "tcp/router:7447"}
            - {name: TAPA_BUS_CONNECT_TIMEOUT_S, value: "120"}
            # Its own login only (tapa_shared.acl): it may serve its endpoints and call what it declares.
            - {name: TAPA_BUS_USER, value: explorer}
            - name: TAPA_BUS_PASSWORD
              valueFrom:
                secretKeyRef: {name: tapa-passwords, key: explorer}
            # The pod's name is its instance id: in its keys, its liveliness token and the probes.
            - name: TAPA_EXPLORER_INSTANCE
              valueFrom:
                fieldRef: {fieldPath: metadata.name}
          # No port of its own: the probes ask the router for its liveliness token.
          startupProbe:
            exec:
              command: [sh, -c, 'exec python -m tapa_shared.probe explorer "$TAPA_EXPLORER_INSTANCE"']
            periodSeconds: 5
            timeoutSeconds: 10
            failureThreshold: 24
          readinessProbe:
            exec:
              command: [sh, -c, 'exec python -m tapa_shared.probe explorer "$TAPA_EXPLORER_INSTANCE"']
            periodSeconds: 15
            timeoutSeconds: 10
          livenessProbe:
            exec:
              command: [sh, -c, 'exec python -m tapa_shared.probe explorer "$TAPA_EXPLORER_INSTANCE"']
            periodSeconds: 30
            timeoutSeconds: 10
            failureThreshold: 3
          resources:
            requests: {cpu: "250m", memory: 512Mi}
            limits: {memory: 1Gi}
