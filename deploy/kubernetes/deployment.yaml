# One pod: one uvicorn process with SRM_WORKERS solver worker processes inside.
# CPU request = workers (a solve is one busy core); memory from the measured RSS under load
# (service process ~215 MiB + per worker ~560 MiB with its prebuilt NLPs, the SRM kernels and
# the C heap it keeps between requests, 2 workers about 1.35 GiB; SRM_WORKER_MEMORY caps each
# worker, docs/deploy.md).
apiVersion: apps/v1
kind: Deployment
metadata:
  name: srm-trajectory
spec:
  replicas: 2
  revisionHistoryLimit: 5
  selector:
    matchLabels:
      app.kubernetes.io/name: srm-trajectory
  strategy:
    type: RollingUpdate
    rollingUpdate:
      maxUnavailable: 0
      maxSurge: 1
  template:
    metadata:
      labels:
        app.kubernetes.io/name: srm-trajectory
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "8000"
        prometheus.io/path: /metrics
    spec:
      # the drain after SIGTERM waits for the requests in flight: at most the hard timeout
      # at the time-limit cap (120 s + 150 s currents allowance + 30 s grace + 5 s), after
      # the preStop pause (10 s)
      terminationGracePeriodSeconds: 330
      automountServiceAccountToken: false
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: srm-trajectory
          image: srm-trajectory
          imagePullPolicy: IfNotPresent
          ports:
            - name: http
              containerPort: 8000
              protocol: TCP
          env:
            - name: HOST
              value: "0.0.0.0"
            - name: PORT
              value: "8000"
            - name: SRM_WORKERS
              value: "2"
            - name: SRM_QUEUE_SIZE
              value: "4"
            - name: SRM_WORKER_MEMORY
              value: "1200000000"
            - name: SRM_SOLVER_TIME_LIMIT_MAX
              value: "120"
            - name: NUMBA_CACHE_DIR
              value: /tmp/numba-cache
            # the torque-speed envelopes of motors other than the default one (2-7 s of
            # simulation each), kept for the pod's other workers and restarted ones
            - name: PLANNER_ENVELOPE_DIR
              value: /tmp/srm-envelopes
            # the robot and motor profiles (GET /v1/profiles): the image's examples; mount a
            # ConfigMap of <name>.json files and point this at it for your own fleet
            - name: SRM_PROFILES_DIR
              value: /srv/examples/profiles
          resources:
            requests:
              cpu: "2"
              memory: 1536Mi
            limits:
              memory: 3Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            privileged: false
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: tmp
              mountPath: /tmp
          # warm-up: every worker solves a tiny plan, compiles the SRM kernels (about 20 s
          # without a kernel cache) and builds its NLPs (about 3 s): up to 5 minutes here
          startupProbe:
            httpGet:
              path: /readyz
              port: http
            periodSeconds: 5
            failureThreshold: 60
            timeoutSeconds: 2
          readinessProbe:
            httpGet:
              path: /readyz
              port: http
            periodSeconds: 2
            failureThreshold: 1
            timeoutSeconds: 2
          livenessProbe:
            httpGet:
              path: /healthz
              port: http
            periodSeconds: 10
            failureThreshold: 6
            timeoutSeconds: 3
          lifecycle:
            # let the endpoint controllers and the balancers drop the pod before it drains
            preStop:
              exec:
                command: ["sleep", "10"]
      volumes:
        - name: tmp
          emptyDir:
            sizeLimit: 512Mi
