# The default rig, like the paper's: four 640x480 cameras in the corners of an 8 m x 4 m room, 2.6 m above
# the floor, each looking at a point 0.9 m above the room's centre. World frame: REP 103 (x along the room,
# y across, z up, floor at z = 0, origin at the room centre). Intrinsics are inline camera_calibration_parsers
# mappings; a real rig would usually point `calibration:` at the files cameracalibrator wrote.
capture_volume: {lower: [-2.5, -1.2, 0.0], upper: [2.5, 1.2, 2.0]}
cameras:
  - name: cam_front_left
    camera_info: &intrinsics
      image_width: 640
      image_height: 480
      camera_matrix: {rows: 3, cols: 3, data: [560.0, 0.0, 319.5, 0.0, 560.0, 239.5, 0.0, 0.0, 1.0]}
      distortion_model: plumb_bob
      distortion_coefficients: {rows: 1, cols: 5, data: [0.0, 0.0, 0.0, 0.0, 0.0]}
      rectification_matrix: {rows: 3, cols: 3, data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]}
      projection_matrix: {rows: 3, cols: 4, data: [560.0, 0.0, 319.5, 0.0, 0.0, 560.0, 239.5, 0.0, 0.0, 0.0, 1.0, 0.0]}
    pose: {position: [3.9, 1.9, 2.6], look_at: [0.0, 0.0, 0.9]}
  - name: cam_front_right
    camera_info: *intrinsics
    pose: {position: [3.9, -1.9, 2.6], look_at: [0.0, 0.0, 0.9]}
  - name: cam_back_right
    camera_info: *intrinsics
    pose: {position: [-3.9, -1.9, 2.6], look_at: [0.0, 0.0, 0.9]}
  - name: cam_back_left
    camera_info: *intrinsics
    pose: {position: [-3.9, 1.9, 2.6], look_at: [0.0, 0.0, 0.9]}
