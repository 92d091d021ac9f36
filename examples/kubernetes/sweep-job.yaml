# A hydro sweep as a Kubernetes Indexed Job: 4 pods, each runs one shard
# (JOB_COMPLETION_INDEX = 0..3, `--shard auto --shards 4`) and writes its part
# to a shared volume. Then `merge-job.yaml` joins the parts. See
# docs/cluster.md for the image and the commands:
#
#   kubectl apply -f examples/kubernetes/sweep-job.yaml
#   kubectl wait --for=condition=complete job/hydro-sweep --timeout=24h
#   kubectl apply -f examples/kubernetes/merge-job.yaml
#
# A pod that is evicted or fails is restarted (backoffLimitPerIndex) and
# resumes its part: the rows already written stay, only the missing runs run.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: hydro-sweep-results
spec:
  accessModes: ["ReadWriteMany"]
  resources:
    requests:
      storage: 1Gi
---
apiVersion: batch/v1
kind: Job
metadata:
  name: hydro-sweep
spec:
  completionMode: Indexed
  completions: 4          # the number of shards: keep equal to --shards
  parallelism: 4
  backoffLimitPerIndex: 3
  # a replacement pod starts only once the old one is gone, so that two pods
  # never write one part (hydro also locks the file)
  podReplacementPolicy: Failed
  # an eviction or a pre-emption is not the shard's fault: retried without
  # counting against backoffLimitPerIndex
  podFailurePolicy:
    rules:
      - action: Ignore
        onPodConditions:
          - type: DisruptionTarget
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: shard
          image: registry.example.com/hydro:latest   # built from examples/kubernetes/Dockerfile
          command: ["/bin/sh", "-c"]
          args:
            - >-
              hydro sweep /opt/hydro/models/lifting_system.hyd --model Fig16
              --sample 'F_A=uniform(40e3,80e3)' --sample 'F_B=uniform(40e3,80e3)'
              --samples 1000 --seed 7
              --metric 'max(abs(cylA.x - cylB.x))' --metric 'final(cylA.x)'
              --shard auto --shards 4
              --out /results/part-$JOB_COMPLETION_INDEX.csv
          env:
            - name: RAYON_NUM_THREADS   # one run at a time per requested core
              value: "1"
          resources:
            requests:
              cpu: "1"
              memory: 256Mi
            limits:
              memory: 1Gi
          volumeMounts:
            - name: results
              mountPath: /results
      volumes:
        - name: results
          persistentVolumeClaim:
            claimName: hydro-sweep-results
