# One Service with both listeners of every ready replica.
apiVersion: v1
kind: Service
metadata:
  name: plateau
  labels:
    app.kubernetes.io/name: plateau
spec:
  selector:
    app.kubernetes.io/name: plateau
  ports:
    - name: http
      port: 8080
      targetPort: http
    - name: ws
      port: 8081
      targetPort: ws
