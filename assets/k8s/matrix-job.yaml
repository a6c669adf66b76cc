# A cpsbench matrix as a Kubernetes Indexed Job: one pod per shard.
#
#   docker build -t cpsbench:latest .      # the repository's Dockerfile
#   kubectl apply -f assets/k8s/matrix-job.yaml
#
# Pod k runs shard $JOB_COMPLETION_INDEX of `completions` into /results/shard-k
# on a shared volume; when the Job completes, combine them:
#
#   cpsbench merge /results/shard-* --out /results/paper
apiVersion: batch/v1
kind: Job
metadata:
  name: cpsbench-paper
spec:
  completionMode: Indexed
  completions: 4
  parallelism: 4
  backoffLimit: 8
  template:
    spec:
      restartPolicy: OnFailure
      containers:
        - name: cpsbench
          # Built from the repository's Dockerfile: /usr/local/bin/cpsbench,
          # /app/envs and /app/assets. Push it where the cluster pulls from.
          image: cpsbench:latest
          command: ["/bin/sh", "-c"]
          args:
            - >-
              cpsbench matrix /app/assets/matrices/paper.toml
              --shard "${JOB_COMPLETION_INDEX}/4" --jobs 2
              --out "/results/shard-${JOB_COMPLETION_INDEX}" --resume --quiet
          resources:
            requests: { cpu: "2", memory: 1Gi }
          volumeMounts:
            - { name: results, mountPath: /results }
      volumes:
        - name: results
          persistentVolumeClaim: { claimName: cpsbench-results }
