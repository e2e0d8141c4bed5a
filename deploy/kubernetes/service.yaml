apiVersion: v1
kind: Service
metadata:
  name: srm-trajectory
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: srm-trajectory
  ports:
    - name: http
      port: 80
      targetPort: http
      protocol: TCP
