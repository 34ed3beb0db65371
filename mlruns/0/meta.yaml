artifact_location: file:///work/wt-demos/mlruns/0
creation_time: 1797367608367
experiment_id: '0'
last_update_time: 1797367608367
lifecycle_stage: active
name: Default
