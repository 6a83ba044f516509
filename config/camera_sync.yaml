# Parameters of the camera_sync node (silpose_ros/ros/camera_sync_node.py), all at their defaults.
# Use: ros2 run silpose_ros camera_sync --ros-args --params-file config/camera_sync.yaml
camera_sync:
  ros__parameters:
    rig_file: ""                       # rig YAML; "" = the built-in default rig (4 cameras, 640x480)
    cameras: [cam_front_left, cam_front_right, cam_back_right, cam_back_left]  # order: the first gives the set stamp
    resolution: "160x120"              # working resolution of the published silhouettes
    image_topic: "{camera}/image_raw"  # input topic pattern
    silhouette_topic: "silhouettes/{camera}"
    slop: 0.02                         # s, largest stamp difference within a set
    queue_size: 10                     # images kept per camera while waiting for a set
    worker_queue: 2                    # complete sets waiting for processing (older ones are dropped)
    workers: 2                         # threads processing the cameras of a set
    background_frames: 20              # sets captured by ~/capture_background
    learn_background_on_start: false   # capture right after start (the scene must be empty)
    background_dir: ""                 # <dir>/<camera>/*.png|jpg, <dir>/<camera>.npz or one .npz per rig; "" = none
    silent_timeout: 3.0                # s without images before a camera is reported silent
    diagnostics_period: 1.0            # s
    # kernel density background model (Elgammal et al. 2000), see silpose_ros/core/background.py
    background_scale: 1.0              # < 1: model on downscaled images (0.5 is about 4x cheaper)
    threshold: 0.002                   # per-channel density threshold; foreground below threshold**channels
    min_sigma: 2.0                     # kernel bandwidth clamp, 8-bit units
    max_sigma: 40.0
    max_samples: 0                     # 0 = all captured frames per pixel
    shadow_suppression: true           # chromaticity + brightness-ratio shadow model (colour cameras)
    shadow_threshold: 0.002
    shadow_min_ratio: 0.5
    shadow_max_ratio: 1.1
    min_chroma_sigma: 1.0
    # clean-up, at camera resolution
    open_size: 3
    close_size: 7
    min_blob_fraction: 0.0005
    max_components: 3
    max_hole_fraction: 0.002
