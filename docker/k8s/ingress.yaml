# One public origin (ingress-nginx): the page and the API on the HTTP port, /ws on the WebSocket
# listener. WebSocket connections stay open for a session's life: the proxy timeouts are an hour
# (plateau closes sessions idle for --idle-timeout first).
apiVersion: networking.k8s.io/v1
kind: Ingress
metadata:
  name: plateau
  labels:
    app.kubernetes.io/name: plateau
  annotations:
    nginx.ingress.kubernetes.io/proxy-read-timeout: "3600"
    nginx.ingress.kubernetes.io/proxy-send-timeout: "3600"
    nginx.ingress.kubernetes.io/proxy-body-size: 16m
spec:
  ingressClassName: nginx
  rules:
    - host: plateau.example.org
      http:
        paths:
          - path: /ws
            pathType: Prefix
            backend:
              service:
                name: plateau
                port:
                  name: ws
          - path: /
            pathType: Prefix
            backend:
              service:
                name: plateau
                port:
                  name: http
