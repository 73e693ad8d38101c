# A Monte Carlo campaign as an Indexed Job: pod k runs shard k+1 of N of the
# suite (`saa-sim suite --shard`), writing /results/<campaign>/shard-<k>/.
# Shards are deterministic slices: N pods then merge-job.yaml give exactly
# the numbers of one unsharded run.
#
#   kubectl apply -f docker/k8s/results-pvc.yaml -f docker/k8s/campaign-job.yaml
#   kubectl wait --for=condition=complete --timeout=6h job/saa-campaign
#   kubectl apply -f docker/k8s/merge-job.yaml
#
# SHARDS must equal `completions`.
apiVersion: batch/v1
kind: Job
metadata:
  name: saa-campaign
  labels:
    app.kubernetes.io/name: saa-hil
    app.kubernetes.io/component: campaign
spec:
  completionMode: Indexed
  completions: 8
  parallelism: 8
  # A shard that fails is retried once on its own, without the others.
  backoffLimitPerIndex: 1
  ttlSecondsAfterFinished: 86400
  template:
    metadata:
      labels:
        app.kubernetes.io/name: saa-hil
        app.kubernetes.io/component: campaign
    spec:
      restartPolicy: Never
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        fsGroup: 10001
      containers:
        - name: shard
          image: saa-hil:latest
          imagePullPolicy: IfNotPresent
          env:
            - name: SHARDS
              value: "8"
            - name: SUITE
              value: suites/campaign-200.toml
            - name: CAMPAIGN
              value: campaign-200
          command: ["/bin/sh", "-c"]
          # Exit 3 means runs failed their pass criteria: in a campaign that
          # is data (unequipped encounters are meant to collide), not a
          # failed shard; 1 (bad input) and 130 (stopped) still fail the pod.
          args:
            - |
              out="/results/$CAMPAIGN/shard-$JOB_COMPLETION_INDEX"
              saa-sim suite "$SUITE" --shard "$((JOB_COMPLETION_INDEX + 1))/$SHARDS" --jobs 2 --out "$out"
              rc=$?
              if [ "$rc" -eq 3 ]; then exit 0; fi
              exit "$rc"
          resources:
            requests:
              cpu: "2"
              memory: 2Gi
            limits:
              memory: 6Gi
          volumeMounts:
            - name: results
              mountPath: /results
      volumes:
        - name: results
          persistentVolumeClaim:
            claimName: saa-results
