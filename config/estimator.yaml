# Parameters of the estimator node (silpose_ros/ros/estimator_node.py), all at their defaults.
# Use: ros2 run silpose_ros estimator --ros-args --params-file config/estimator.yaml
# Types matter: integers without a decimal point, floating-point values with one (0.0, not 0).
estimator:
  ros__parameters:
    rig_file: ""                       # rig YAML; "" = the built-in default rig (4 cameras); same as camera_sync's
    cameras: [cam_front_left, cam_front_right, cam_back_right, cam_back_left]
    resolution: "160x120"              # must equal camera_sync's resolution
    silhouette_topic: "silhouettes/{camera}"
    avatar_file: ""                    # avatar YAML; "" = the built-in avatar (22 DOF)
    body_height: 1.75                  # m
    world_frame: "world"               # frame_id of joint_states and ~/keypoints
    queue_size: 10                     # stamps kept while waiting for a complete set
    silent_timeout: 3.0                # s without silhouettes before a camera is reported silent
    diagnostics_period: 1.0            # s
    # --- these change at run time (ros2 param set /estimator nover 20); they apply from the next frame
    mode: "tracking"                   # single: the paper's protocol, every frame from scratch; tracking: from the last pose
    nover: 10                          # max tests per temperature step = nover * DOF
    nlimit: 5                          # a step ends after nlimit * DOF accepted moves; stop below 0.2 * nlimit * DOF
    cooling: 0.9                       # temperature factor per step
    start_temperature: 0.0             # 0.0 = automatic (from the residual changes of random moves at the start pose)
    seed: 0
    restarts: 12                        # annealing chains from the best silhouette-derived start poses
    prune_after_steps: 6               # successive halving: the better half goes on after 6, 12, 24 ... steps
    survivors: 2                       # ... until this many chains are left; they run to their end
    turned_round_ratio: 1.3            # single mode: refine the winner turned round if within 1.3x (0 = never)
    turned_round_gain: 0.9             # ... and take it only below 0.9x the winner's residual
    tracking_start_temperature: 0.0    # 0.0 = automatic
    tracking_step_scale: 0.4           # smaller moves when starting from the last pose
    frame_policy: "latest"             # latest: newest set, skip the rest (live); all: every set in order (replay)
    publish_residual_image: true       # ~/residual_image, computed only while subscribed
