# Detector replicas: each pod serves tapa/detector/<pod name>/detect and the explorer spreads frames over
# the live ones (least loaded first, retried on another when one dies). Scale freely:
#   kubectl -n tapa scale deployment/detector --replicas=6   (or let the HorizontalPodAutoscaler below)
apiVersion: apps/v1
kind: Deployment
metadata:
  name: detector
  namespace: tapa
  labels: {app.kubernetes.io/name: detector, app.kubernetes.io/part-of: tapa}
spec:
  replicas: 3
  selector:
    matchLabels: {app.kubernetes.io/name: detector}
  template:
    metadata:
      labels: {app.kubernetes.io/name: detector, app.kubernetes.io/part-of: tapa}
    spec:
      containers:
        - name: detector
          image: tapa-detector:latest
          imagePullPolicy: IfNotPresent
          command: [tapa-detector, serve]
          env:
            - {name: TAPA_BUS_CONNECT, value: "tcp/router:7447"}
            - {name: TAPA_BUS_CONNECT_TIMEOUT_S, value: "120"}
            # Its own login only (tapa_shared.acl): it may serve its endpoints and call what it declares.
            - {name: TAPA_BUS_USER, value: detector}
            - name: TAPA_BUS_PASSWORD
              valueFrom:
                secretKeyRef: {name: tapa-passwords, key: detector}
            # The pod's name is its instance id: in its keys, its liveliness token and the probes.
            - name: TAPA_DETECTOR_INSTANCE
              valueFrom:
                fieldRef: {fieldPath: metadata.name}
          # No port of its own: the probes ask the router for its liveliness token.
          startupProbe:
            exec:
              command: [sh, -c, 'exec python -m tapa_shared.probe detector "$TAPA_DETECTOR_INSTANCE"']
            periodSeconds: 5
            timeoutSeconds: 10
            failureThreshold: 24
          readinessProbe:
            exec:
              command: [sh, -c, 'exec python -m tapa_shared.probe detector "$TAPA_DETECTOR_INSTANCE"']
            periodSeconds: 15
            timeoutSeconds: 10
          livenessProbe:
            exec:
              command: [sh, -c, 'exec python -m tapa_shared.probe detector "$TAPA_DETECTOR_INSTANCE"']
            periodSeconds: 30
            timeoutSeconds: 10
            failureThreshold: 3
          resources:
            requests: {cpu: "250m", memory: 512Mi}
            limits: {memory: 2Gi}
---
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: detector
  namespace: tapa
  labels: {app.kubernetes.io/name: detector, app.kubernetes.io/part-of: tapa}
spec:
  scaleTargetRef: {apiVersion: apps/v1, kind: Deployment, name: detector}
  minReplicas: 1
  maxReplicas: 8
  metrics:
    - type: Resource
      resource:
        name: cpu
        target: {type: Utilization, averageUtilization: 75}
