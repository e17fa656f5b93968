# The simulator: the 120 iTHOR scenes rendered on the CPU. Serves tapa/sim/**; one replica is enough
# (complete queryables: a second one would take its share of nothing, every query goes to one of them).
apiVersion: apps/v1
kind: Deployment
metadata:
  name: sim
  namespace: tapa
  labels: {app.kubernetes.io/name: sim, app.kubernetes.io/part-of: tapa}
spec:
  replicas: 1
  selector:
    matchLabels: {app.kubernetes.io/name: sim}
  template:
    metadata:
      labels: {app.kubernetes.io/name: sim, app.kubernetes.io/part-of: tapa}
    spec:
      containers:
        - name: sim
          image: tapa-sim:latest
          imagePullPolicy: IfNotPresent
          command: [tapa-sim, serve]
          env:
            - {name: TAPA_BUS_CONNECT, value: "tcp/router:7447"}
            - {name: TAPA_BUS_CONNECT_TIMEOUT_S, value: "120"}
            # Its own login only (tapa_shared.acl): it may serve its endpoints and call what it declares.
            - {name: TAPA_BUS_USER, value: sim}
            - name: TAPA_BUS_PASSWORD
              valueFrom:
                secretKeyRef: {name: tapa-passwords, key: sim}
            # The pod's name is its instance id: in its keys, its liveliness token and the probes.
            - name: TAPA_SIM_INSTANCE
              valueFrom:
                fieldRef: {fieldPath: metadata.name}
          # No port of its own: the probes ask the router for its liveliness token.
          startupProbe:
            exec:
              command: [sh, -c, 'exec python -m tapa_shared.probe sim "$TAPA_SIM_INSTANCE"']
            periodSeconds: 5
            timeoutSeconds: 10
            failureThreshold: 24
          readinessProbe:
            exec:
              command: [sh, -c, 'exec python -m tapa_shared.probe sim "$TAPA_SIM_INSTANCE"']
            periodSeconds: 15
            timeoutSeconds: 10
          livenessProbe:
            exec:
              command: [sh, -c, 'exec python -m tapa_shared.probe sim "$TAPA_SIM_INSTANCE"']
            periodSeconds: 30
            timeoutSeconds: 10
            failureThreshold: 3
          resources:
            requests: {cpu: "500m", memory: 1Gi}
            limits: {memory: 2Gi}
