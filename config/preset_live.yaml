# Preset "live": tracking at 30 Hz on two cores (issue 13): 160x120, nover 3, nlimit 2, no swap check, fresh searches of 4 chains; see README "Live at 30 Hz".
# Generated from silpose_ros/pipeline/ (param_table.py, presets.py) by `silpose params --write-config config`; edit those.
# One file configures a whole run (both nodes); every --params takes the name:
#   silpose run --params live
#   ros2 launch silpose_ros silpose.launch.py params_file:=$(ros2 pkg prefix silpose_ros)/share/silpose_ros/config/preset_live.yaml
camera_sync:
  ros__parameters:
    # --- inputs, outputs and frames
    # rig YAML file ('' = the built-in default rig: 4 cameras, 640x480); the same in both nodes
    rig_file: ""
    # cameras to use, in order; the first gives the set stamp (default: the rig's cameras)
    # cameras: [cam_front_left, cam_front_right, cam_back_right, cam_back_left]   # unset: all the rig's
    # working resolution of the silhouettes, WIDTHxHEIGHT (4:3, width 80..640); camera_sync publishes and the
    #   estimator expects it
    resolution: "160x120"
    # input topic pattern; {camera} is replaced by the camera name
    image_topic: "{camera}/image_raw"
    # raw: sensor_msgs/Image on image_topic; compressed: sensor_msgs/CompressedImage (jpeg/png) on
    #   <image_topic>/compressed, decoded in the worker; one of raw, compressed
    image_transport: "raw"
    # image subscriptions: best_effort (sensor data, reaches every publisher), auto (reliable, depth 10, while
    #   every publisher of the topic offers reliable, which lost fewest frames in silpose bench --qos; best effort
    #   while any offers best effort, which a reliable subscription cannot receive), or reliable;
    #   qos_overrides.<topic>.subscription.* still win; one of auto, reliable, best_effort
    image_qos: "auto"
    # each camera's intrinsics: file (the rig file), topic (camera_info_topic) or auto (the rig file's where it
    #   gives them, else the topic); the poses always come from the rig file; one of file, topic, auto
    intrinsics_source: "auto"
    # sensor_msgs/CameraInfo topic pattern of the drivers; {camera} is replaced by the camera name
    camera_info_topic: "{camera}/camera_info"
    # largest difference of camera_info's K from the rig file's, as a fraction of the file's fx, before it is
    #   reported as a mismatch; 0.0 .. 1.0
    intrinsics_tolerance: 0.01
    # silhouette topic pattern (camera_sync's output, the estimator's input); {camera} is replaced by the camera
    #   name
    silhouette_topic: "silhouettes/{camera}"
    # edge distance map topic pattern (mono8, the silhouette's header): camera_sync publishes a set's maps while
    #   someone subscribes, the estimator subscribes while edge_weight > 0; {camera} is replaced by the camera name
    edge_topic: "edges/{camera}"
    # parent frame of the cameras' static transforms (world_frame -> <camera>_optical_frame)
    world_frame: "world"
    # publish the rig as static transforms world_frame -> <camera>_optical_frame on /tf_static (transient local);
    #   needs tf2_msgs, which a ROS install has and PyPI does not
    publish_camera_tf: true
    # largest stamp difference within a set, s; 0.0 .. 1.0
    slop: 0.02
    # --- queues, threads and timers
    # images kept per camera while waiting for a set; 1 .. 1000
    queue_size: 10
    # complete sets waiting for processing; older ones are dropped; 1 .. 100
    worker_queue: 2
    # threads processing the cameras of a set; 1 .. 64
    workers: 2
    # warn about cameras without input for this long, s; 0.1 .. 3600.0
    silent_timeout: 3.0
    # leave a camera out of the sets once its newest usable image is this far (in stamps) behind the others and the
    #   others have waited this long for it, s; it is back with its next image; 0.01 .. 60.0
    missing_timeout: 0.5
    # refuse a camera's images while its clock offset (stamps against arrival times) exceeds this, s; arrival times
    #   also hold the transport delay of each image, a few ms to tens of ms, so this is wider than the slop; 0.001
    #   .. 60.0
    max_clock_offset: 0.1
    # fewest cameras a set may have once cameras are missing (capped at the rig's count, so a rig of that many or
    #   fewer needs them all); with fewer, camera_sync publishes no set, the estimator estimates none and the
    #   offline tools skip the set (too_few_cameras); 2 .. 64
    min_cameras: 3
    # period of /diagnostics, s; 0.05 .. 60.0
    diagnostics_period: 1.0
    # --- kernel density background model (Elgammal et al. 2000), see silpose_ros/core/background.py
    # synchronised sets to learn the background from (~/capture_background, learn_background_on_start); 2 .. 1000
    background_frames: 20
    # learn a captured background even when the scene does not look empty (motion between the frames, or a
    #   difference from the background in use); for the rare studio that needs it
    background_force: false
    # capture the background from the first sets after start (the scene must be empty)
    learn_background_on_start: false
    # load backgrounds at start: <dir>/<camera>/*.png|jpg, <dir>/<camera>.npz, or one .npz with an array per camera
    #   ('' = none)
    background_dir: ""
    # run the background model on images area-downscaled by this factor, and rectify the mask at that size (0 = at
    #   the working resolution, the cheapest; 1 = at the camera resolution, the mask rectified there; else 0.05 ..
    #   1; opening and closing sizes scale with it); 0.0 .. 1.0
    background_scale: 0.0
    # with background_scale < 1, coarse to fine: the model also learns at the camera resolution and re-decides
    #   there the pixels of the coarse silhouette's rim, this many model pixels deep and one outside, and around
    #   what the coarse test took for foreground next to the largest blob; each such pixel becomes the fraction of
    #   its camera pixels found foreground (0 = off: the coarse mask alone; keeps thin limbs, for about 3.5 core-ms
    #   more per set of four 640x480 images and about 1 s more learning per camera); 0 .. 16
    refine_band: 2
    # per-channel kernel density threshold (8-bit units^-1): a pixel is foreground when its density is below
    #   threshold**channels; 1e-30 .. 1.0
    threshold: 0.002
    # smallest kernel bandwidth, 8-bit intensity units; 0.01 .. 255.0
    min_sigma: 2.0
    # largest kernel bandwidth, 8-bit intensity units (>= min_sigma); 0.01 .. 1000.0
    max_sigma: 40.0
    # evaluate at most this many of the learnt frames per pixel (0 = all); faster; 0 .. 100000
    max_samples: 0
    # relabel shadows and mild highlights as background (chromaticity model, colour cameras only)
    shadow_suppression: true
    # per-channel density threshold of the chromaticity (shadow) model; 1e-30 .. 1.0
    shadow_threshold: 0.002
    # darkest brightness ratio image/background still taken for a shadow; 0.0 .. 1.0
    shadow_min_ratio: 0.5
    # brightest ratio still taken for a mild highlight; 1.0 .. 10.0
    shadow_max_ratio: 1.1
    # smallest chromaticity bandwidth (chromaticity * 255); 0.01 .. 255.0
    min_chroma_sigma: 1.0
    # --- clean-up of the silhouettes, pixels and fractions at camera resolution
    # morphological opening, pixels (0/1 = off); 0 .. 101
    open_size: 3
    # morphological closing, pixels (0/1 = off); 0 .. 101
    close_size: 7
    # drop foreground blobs smaller than this fraction of the image; 0.0 .. 1.0
    min_blob_fraction: 0.0005
    # keep at most this many largest blobs (0 = all); 0 .. 100000
    max_components: 3
    # fill holes smaller than this fraction of the image (0 = off); 0.0 .. 1.0
    max_hole_fraction: 0.002
    # a pixel on the rim of the foreground whose colour distance from the background is below this fraction of its
    #   foreground neighbours' largest is taken for partly covered and dropped (keeps silhouettes from growing half
    #   a pixel at a reduced model size; 0 = off); 0.0 .. 1.0
    edge_coverage: 0.4
estimator:
  ros__parameters:
    # --- inputs, outputs and frames
    # rig YAML file ('' = the built-in default rig: 4 cameras, 640x480); the same in both nodes
    rig_file: ""
    # cameras to use, in order; the first gives the set stamp (default: the rig's cameras)
    # cameras: [cam_front_left, cam_front_right, cam_back_right, cam_back_left]   # unset: all the rig's
    # working resolution of the silhouettes, WIDTHxHEIGHT (4:3, width 80..640); camera_sync publishes and the
    #   estimator expects it
    resolution: "160x120"
    # each camera's intrinsics: file (the rig file), topic (camera_info_topic) or auto (the rig file's where it
    #   gives them, else the topic); the poses always come from the rig file; one of file, topic, auto
    intrinsics_source: "auto"
    # sensor_msgs/CameraInfo topic pattern of the drivers; {camera} is replaced by the camera name
    camera_info_topic: "{camera}/camera_info"
    # largest difference of camera_info's K from the rig file's, as a fraction of the file's fx, before it is
    #   reported as a mismatch; 0.0 .. 1.0
    intrinsics_tolerance: 0.01
    # silhouette topic pattern (camera_sync's output, the estimator's input); {camera} is replaced by the camera
    #   name
    silhouette_topic: "silhouettes/{camera}"
    # edge distance map topic pattern (mono8, the silhouette's header): camera_sync publishes a set's maps while
    #   someone subscribes, the estimator subscribes while edge_weight > 0; {camera} is replaced by the camera name
    edge_topic: "edges/{camera}"
    # avatar model YAML ('' = the built-in avatar, 22 DOF)
    avatar_file: ""
    # body height of the person, m (scales the avatar); 0 = the avatar file's own height (1.75 for the built-in
    #   avatar, the fitted height for a file from silpose fit-body); else 0.8 .. 2.4 (what the avatar allows)
    body_height: 0.0
    # frame_id of joint_states and ~/keypoints
    world_frame: "world"
    # publish the URDF of the body in use on robot_description (transient local); false where robot_state_publisher
    #   publishes it, as in the launch file
    publish_robot_description: true
    # publish the avatar's link transforms on /tf from its own forward kinematics, for installs without
    #   robot_state_publisher (the launch file runs robot_state_publisher and keeps this false); needs tf2_msgs,
    #   which a ROS install has and PyPI does not
    publish_tf: false
    # --- queues, threads and timers
    # stamps kept while waiting for a complete set; 1 .. 1000
    queue_size: 10
    # warn about cameras without input for this long, s; 0.1 .. 3600.0
    silent_timeout: 3.0
    # fewest cameras a set may have once cameras are missing (capped at the rig's count, so a rig of that many or
    #   fewer needs them all); with fewer, camera_sync publishes no set, the estimator estimates none and the
    #   offline tools skip the set (too_few_cameras); 2 .. 64
    min_cameras: 3
    # period of /diagnostics, s; 0.05 .. 60.0
    diagnostics_period: 1.0
    # latest: estimate the newest set, skipping older ones (live); all: every set in order (replay); one of latest,
    #   all
    frame_policy: "latest"
    # 'i/n': this estimator is shard i of n that share one camera_sync's sets, each set estimated by the one shard
    #   a hash of its stamp picks, all publishing on the same topics; n > 1 needs mode single ('0/1': every set)
    shard: "0/1"
    # compute ~/residual_image (only while it has subscribers)
    publish_residual_image: true
    # --- live body fit (~/fit_body): read at each call
    # where ~/fit_body writes the fitted avatar file, its URDF beside it ('' =
    #   $ROS_HOME/silpose_ros/fitted_avatar.yaml, ROS_HOME ~/.ros when unset)
    body_fit_file: ""
    # sets with the whole person in view that ~/fit_body fits on; 5 .. 1000
    body_fit_sets: 10
    # shape rounds of ~/fit_body after its height scan; 1 .. 20
    body_fit_rounds: 2
    # least time between the stamps of two sets ~/fit_body takes, s (spreads them over the motion); 0.0 .. 60.0
    body_fit_interval: 0.5
    # ~/fit_body collects sets for at most this long, s; then it fits on those it has (at least 5) or refuses; 0.1
    #   .. 3600.0
    body_fit_timeout: 30.0
    # --- annealing schedule (paper section 3.1); these change at run time, from the next frame
    # single: every frame from the silhouettes alone (the paper's protocol); tracking: start from the previous
    #   frame's estimate; one of single, tracking
    mode: "tracking"
    # max tests per temperature step = nover * DOF (paper: 2..50); a schedule whose chains would need more than 1
    #   GiB is refused; 1 .. 1000
    nover: 3
    # a temperature step ends after nlimit * DOF accepted moves; the run stops after a step below 0.2 * nlimit *
    #   DOF; 1 .. 10000
    nlimit: 2
    # temperature factor per step; 0.01 .. 0.999
    cooling: 0.9
    # start temperature of single-mode runs (0 = automatic, from the residual changes of random moves at the start
    #   pose); 0.0 .. 1000000.0
    start_temperature: 0.0
    # seed of the annealing's random stream (every set uses it); 0 .. 2147483647
    seed: 0
    # --- start poses, restarts and tracking; these change at run time, from the next frame
    # annealing chains from the best silhouette-derived start poses (single mode and a tracking re-start); at most
    #   heading_candidates; 1 .. 64
    restarts: 20
    # successive halving: the better half of the chains goes on after this many temperature steps, then after twice
    #   as many, ... (0 = every chain in full); 0 .. 1000
    prune_after_steps: 6
    # chains that successive halving runs to their end; 1 .. 64
    survivors: 2
    # single mode: refine the winner turned round when its residual is within this factor of the winner's (0 =
    #   never); 0.0 .. 100.0
    turned_round_ratio: 1.3
    # the turned-round refinement replaces the winner only below this factor of its residual; 0.01 .. 1.0
    turned_round_gain: 0.9
    # start temperature in tracking mode (0 = automatic: the automatic rule times tracking_temperature_factor); 0.0
    #   .. 1000000.0
    tracking_start_temperature: 0.0
    # step size factor of the generator in tracking mode (smaller moves when starting from the last pose); 0.001 ..
    #   10.0
    tracking_step_scale: 0.4
    # --- generator and safety limits of the annealing; rarely changed
    # evenly spaced headings tried for each start posture; 1 .. 360
    heading_candidates: 20
    # tracking mode: factor on the automatic start temperature (also of the turned-round refinement); 1e-06 ..
    #   100.0
    tracking_temperature_factor: 0.5
    # tracking mode: every frame, also start from the previous pose with its arms and its legs swapped left and
    #   right and turned round (each after the posture search)
    tracking_swap_check: false
    # tracking mode: also start from the previous pose plus this factor times the motion of the last frame (0 =
    #   off); 0.0 .. 2.0
    tracking_velocity_prior: 0.0
    # tracking mode: search afresh from the silhouettes when the residual exceeds this factor times the reference
    #   (recovery_reference; 0 = off); 0.0 .. 100.0
    recovery_residual_ratio: 1.1
    # tracking mode: what the residual jump is measured against: search = the lowest residual since the last fresh
    #   search, that search included (does not creep up with a slow drift); median = the median of the last
    #   recovery_window frames; one of search, median
    recovery_reference: "search"
    # tracking mode: frames whose median residual the residual jump is measured against (recovery_reference
    #   median); 1 .. 1000
    recovery_window: 5
    # tracking mode: search afresh when the root moves more than this in one frame, m (0 = off); 0.0 .. 10.0
    recovery_max_root_step: 0.3
    # tracking mode: search afresh when a joint (or the heading) turns more than this in one frame, rad (0 = off);
    #   0.0 .. 10.0
    recovery_max_joint_step: 1.0
    # tracking mode: search afresh when a limb has less than this share of its points on a silhouette (0 = off);
    #   0.0 .. 1.0
    recovery_min_limb_support: 0.5
    # tracking mode: search afresh at least every this many frames (0 = never); 0 .. 100000
    recovery_interval: 0
    # tracking mode: chains of a fresh search from the silhouettes, fewer for a cheaper search than single mode's
    #   (0 = restarts); 0 .. 64
    recovery_restarts: 4
    # tracking mode: a fresh search replaces the tracking result only when its residual is below (1 - this) times
    #   the tracking result's, (1 - twice this) when the fresh pose jumps from the last pose beyond the root or
    #   joint step limits and further than the tracking result; 0.0 .. 0.49
    recovery_margin: 0.05
    # weight of the edge term (the body parts' outlines against the colour images' edges, README "A second cue:
    #   edges") in a refinement of Eq. 1 + this x edges after the search; live, the estimator subscribes to
    #   edge_topic while this is > 0 (camera_sync publishes the maps while subscribed), and a set without its maps
    #   is Eq. 1 alone with a WARN on /diagnostics; process-bag and process-video compute the maps themselves (0 =
    #   Eq. 1 alone, the paper's energy); 0.0 .. 10.0
    edge_weight: 0.0
    # fewest silhouette pixels per camera for a camera to count; with fewer than two such cameras the set has no
    #   person; 0 .. 1000000
    min_silhouette_pixels: 20
    # automatic start temperature: acceptance probability of an average worse move at the start pose; 0.001 ..
    #   0.999
    initial_acceptance: 0.5
    # generator: probability of setting a joint to a uniform value instead of a small change; 0.0 .. 1.0
    random_move_probability: 0.2
    # generator: factor on the joints' typical steps; 0.001 .. 100.0
    step_scale: 1.0
    # generator: the steps shrink with sqrt(T / T0) down to this factor; 0.001 .. 1.0
    min_step_factor: 0.1
    # a run ends once the temperature falls below this fraction of the start temperature; 1e-12 .. 0.999
    min_temperature_ratio: 0.001
    # a run ends after this many temperature steps at most; 1 .. 100000
    max_temperature_steps: 500
    # proposals evaluated together (speculative batches; the chain is the same for any value, 1 = one at a time); 1
    #   .. 4096
    max_batch: 64
