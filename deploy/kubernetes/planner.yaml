# Planner replicas: llama.cpp on one thread each, so about one replica per core; each pod serves
# tapa/planner/<pod name>/plan and the gateway sends each plan to the least loaded live one.
#   kubectl -n tapa scale deployment/planner --replicas=4   (or let the HorizontalPodAutoscaler below)
apiVersion: apps/v1
kind: Deployment
metadata:
  name: planner
  namespace: tapa
  labels: {app.kubernetes.io/name: planner, app.kubernetes.io/part-of: tapa}
spec:
  replicas: 1
  selector:
    matchLabels: {app.kubernetes.io/name: planner}
  template:
    metadata:
      labels: {app.kubernetes.io/name: planner, app.kubernetes.io/part-of: tapa}
    spec:
      containers:
        - name: planner
          image: tapa-planner:latest
          imagePullPolicy: IfNotPresent
          command: [tapa-planner, serve]
          env:
            - {name: TAPA_BUS_CONNECT, value: "tcp/router:7447"}
            - {name: TAPA_BUS_CONNECT_TIMEOUT_S, value: "120"}
            # Its own login only (tapa_shared.acl): it may serve its endpoints and call what it declares.
            - {name: TAPA_BUS_USER, value: planner}
            - name: TAPA_BUS_PASSWORD
              valueFrom:
                secretKeyRef: {name: tapa-passwords, key: planner}
            # The pod's name is its instance id: in its keys, its liveliness token and the probes.
            - name: TAPA_PLANNER_INSTANCE
              valueFrom:
                fieldRef: {fieldPath: metadata.name}
            - {name: OMP_WAIT_POLICY, value: PASSIVE}
          # No port of its own: the probes ask the router for its liveliness token.
          startupProbe:
            exec:
              command: [sh, -c, 'exec python -m tapa_shared.probe planner "$TAPA_PLANNER_INSTANCE"']
            periodSeconds: 5
            timeoutSeconds: 10
            failureThreshold: 60
          readinessProbe:
            exec:
              command: [sh, -c, 'exec python -m tapa_shared.probe planner "$TAPA_PLANNER_INSTANCE"']
            periodSeconds: 15
            timeoutSeconds: 10
          livenessProbe:
            exec:
              command: [sh, -c, 'exec python -m tapa_shared.probe planner "$TAPA_PLANNER_INSTANCE"']
            periodSeconds: 30
            timeoutSeconds: 10
            failureThreshold: 3
          resources:
            requests: {cpu: "1", memory: 768Mi}
            limits: {memory: 2Gi}
---
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: planner
  namespace: tapa
  labels: {app.kubernetes.io/name: planner, app.kubernetes.io/part-of: tapa}
spec:
  scaleTargetRef: {apiVersion: apps/v1, kind: Deployment, name: planner}
  minReplicas: 1
  maxReplicas: 4
  metrics:
    - type: Resource
      resource:
        name: cpu
        target: {type: Utilization, averageUtilization: 75}
