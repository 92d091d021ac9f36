# The merge step of examples/kubernetes/sweep-job.yaml: after that Job is
# complete, join its parts into the table a one-machine sweep writes.
# `hydro merge` refuses missing, repeated or unfinished shards, naming them.
#
#   kubectl wait --for=condition=complete job/hydro-sweep --timeout=24h
#   kubectl apply -f examples/kubernetes/merge-job.yaml
#   kubectl logs job/hydro-sweep-merge
apiVersion: batch/v1
kind: Job
metadata:
  name: hydro-sweep-merge
spec:
  backoffLimit: 0
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: registry.example.com/hydro:latest
          command: ["/bin/sh", "-c"]
          args:
            - hydro merge /results/part-*.csv --out /results/sweep.csv && wc -l /results/sweep.csv
          volumeMounts:
            - name: results
              mountPath: /results
      volumes:
        - name: results
          persistentVolumeClaim:
            claimName: hydro-sweep-results
