# Preset "balanced": Table 1 row 11 (160x120, nover 10, nlimit 5): good accuracy at interactive rates.
# One file configures a whole run (both nodes):
#   silpose run --params config/preset_balanced.yaml
#   ros2 launch silpose_ros silpose.launch.py params_file:=$(ros2 pkg prefix silpose_ros)/share/silpose_ros/config/preset_balanced.yaml
# camera_sync keys: see config/camera_sync.yaml; estimator keys: see config/estimator.yaml.
camera_sync:
  ros__parameters:
    rig_file: ""
    cameras: [cam_front_left, cam_front_right, cam_back_right, cam_back_left]
    resolution: "160x120"
    image_topic: "{camera}/image_raw"
    silhouette_topic: "silhouettes/{camera}"
    slop: 0.02
    queue_size: 10
    worker_queue: 2
    workers: 2
    background_frames: 20
    learn_background_on_start: false   # true: learn the background from the first sets (keep the room empty)
    background_dir: ""
    silent_timeout: 3.0
    diagnostics_period: 1.0
    threshold: 0.002
    min_sigma: 2.0
    max_sigma: 40.0
    max_samples: 0
    shadow_suppression: true
    shadow_threshold: 0.002
    shadow_min_ratio: 0.5
    shadow_max_ratio: 1.1
    min_chroma_sigma: 1.0
    open_size: 3
    close_size: 7
    min_blob_fraction: 0.0005
    max_components: 3
    max_hole_fraction: 0.002
estimator:
  ros__parameters:
    rig_file: ""
    cameras: [cam_front_left, cam_front_right, cam_back_right, cam_back_left]
    resolution: "160x120"                   # must equal camera_sync's
    silhouette_topic: "silhouettes/{camera}"
    avatar_file: ""
    body_height: 1.75
    world_frame: "world"
    queue_size: 10
    silent_timeout: 3.0
    diagnostics_period: 1.0
    mode: "tracking"
    nover: 10
    nlimit: 5
    cooling: 0.9
    start_temperature: 0.0
    seed: 0
    restarts: 12
    prune_after_steps: 6
    survivors: 2
    turned_round_ratio: 1.3
    turned_round_gain: 0.9
    tracking_start_temperature: 0.0
    tracking_step_scale: 0.4
    frame_policy: "latest"
    publish_residual_image: true
