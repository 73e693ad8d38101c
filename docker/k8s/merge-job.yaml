# The merge step of a campaign: after every shard of campaign-job.yaml has
# completed, one pod merges /results/<campaign>/shard-*/ into
# /results/<campaign>/merged/ (suite.json with the risk ratio, index.html,
# runs.jsonl, junit.xml). `saa-sim merge` refuses shards of different suites
# and reports missing shards (`complete: false`).
apiVersion: batch/v1
kind: Job
metadata:
  name: saa-campaign-merge
  labels:
    app.kubernetes.io/name: saa-hil
    app.kubernetes.io/component: merge
spec:
  backoffLimit: 1
  ttlSecondsAfterFinished: 86400
  template:
    metadata:
      labels:
        app.kubernetes.io/name: saa-hil
        app.kubernetes.io/component: merge
    spec:
      restartPolicy: Never
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        fsGroup: 10001
      containers:
        - name: merge
          image: saa-hil:latest
          imagePullPolicy: IfNotPresent
          env:
            - name: CAMPAIGN
              value: campaign-200
          command: ["/bin/sh", "-c"]
          args:
            - |
              dir="/results/$CAMPAIGN"
              saa-sim merge "$dir"/shard-* --out "$dir/merged" --junit "$dir/merged/junit.xml"
              rc=$?
              if [ "$rc" -eq 3 ]; then exit 0; fi
              exit "$rc"
          resources:
            requests:
              cpu: 250m
              memory: 512Mi
            limits:
              memory: 2Gi
          volumeMounts:
            - name: results
              mountPath: /results
      volumes:
        - name: results
          persistentVolumeClaim:
            claimName: saa-results
