# Parameters of the camera_sync node, all at their defaults.
# Generated from silpose_ros/pipeline/ (param_table.py, presets.py) by `silpose params --write-config config`; edit those.
# Use: ros2 run silpose_ros camera_sync --ros-args --params-file config/camera_sync.yaml
# Types matter: integers without a decimal point, floating-point values with one (0.0, not 0).
camera_sync:
  ros__parameters:
    # --- inputs, outputs and frames
    # rig YAML file ('' = the built-in default rig: 4 cameras, 640x480); the same in both nodes
    rig_file: ""
    # cameras to use, in order; the first gives the set stamp (default: the rig's cameras)
    cameras: [cam_front_left, cam_front_right, cam_back_right, cam_back_left]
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
