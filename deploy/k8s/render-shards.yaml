# A relight render as a Kubernetes Indexed Job: completion index K of M renders shard K/M
# into the shared volume, and a second Job merges the parts once this one has completed
# (kubectl wait --for=condition=complete job/relight-shards, then apply merge-job below).
# Not tested here; deploy/slurm/test.sh tests the same commands under Slurm.
#
# The image needs the relight binary at /usr/local/bin/relight (`cargo build --release`),
# and the scene and probe in the volume. A pod that is evicted and restarted continues its
# part (--resume auto), so the merge stays bit-identical.
apiVersion: batch/v1
kind: Job
metadata:
  name: relight-shards
spec:
  completionMode: Indexed
  completions: 16        # M
  parallelism: 16
  backoffLimitPerIndex: 3
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: shard
          image: relight:latest
          command: ["/bin/sh", "-c"]
          args:
            - >-
              relight render /data/model.glb --probe /data/place.exr
              --size 3840x2160 --spp 4096 --quiet
              --shard "$JOB_COMPLETION_INDEX/16" -o "/data/parts/part_$JOB_COMPLETION_INDEX.rla"
              --resume auto
          resources:
            requests: { cpu: "4", memory: "4Gi" }
          volumeMounts:
            - { name: data, mountPath: /data }
      volumes:
        - name: data
          persistentVolumeClaim: { claimName: relight-data }
---
apiVersion: batch/v1
kind: Job
metadata:
  name: relight-merge
spec:
  template:
    spec:
      restartPolicy: OnFailure
      containers:
        - name: merge
          image: relight:latest
          command: ["/bin/sh", "-c", "relight merge /data/parts/part_*.rla -o /data/model.exr"]
          volumeMounts:
            - { name: data, mountPath: /data }
      volumes:
        - name: data
          persistentVolumeClaim: { claimName: relight-data }
