# Everything of the stack lives in one namespace; the Secrets come from secrets.py (fresh each time).
apiVersion: v1
kind: Namespace
metadata:
  name: tapa
  labels:
    app.kubernetes.io/part-of: tapa
