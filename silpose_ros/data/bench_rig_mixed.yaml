# A second rig for `silpose bench --motion`: the same 8 m x 4 m room, four 640x480 cameras with other lenses,
# heights and places than the default rig's four corner cameras. A wide lens high on the middle of the +y wall,
# a long lens at chest height on the +x end wall, a normal lens high in the -x/-y corner, and a wide lens low on
# the -y wall; principal points off the image centre, as real calibrations give them. World frame as in
# default_rig.yaml (REP 103: x along the room, y across, z up, origin at the floor's centre).
capture_volume: {lower: [-2.5, -1.2, 0.0], upper: [2.5, 1.2, 2.0]}
cameras:
  - name: cam_wall_wide
    camera_info:
      image_width: 640
      image_height: 480
      camera_matrix: {rows: 3, cols: 3, data: [380.0, 0.0, 322.4, 0.0, 381.5, 236.8, 0.0, 0.0, 1.0]}
      distortion_model: plumb_bob
      distortion_coefficients: {rows: 1, cols: 5, data: [0.0, 0.0, 0.0, 0.0, 0.0]}
    pose: {position: [0.2, 1.9, 2.3], look_at: [0.0, 0.0, 0.9]}
  - name: cam_end_long
    camera_info:
      image_width: 640
      image_height: 480
      camera_matrix: {rows: 3, cols: 3, data: [700.0, 0.0, 316.9, 0.0, 700.0, 243.1, 0.0, 0.0, 1.0]}
      distortion_model: plumb_bob
      distortion_coefficients: {rows: 1, cols: 5, data: [0.0, 0.0, 0.0, 0.0, 0.0]}
    pose: {position: [3.9, -1.0, 1.4], look_at: [0.0, 0.0, 0.95]}
  - name: cam_corner_high
    camera_info:
      image_width: 640
      image_height: 480
      camera_matrix: {rows: 3, cols: 3, data: [520.0, 0.0, 318.2, 0.0, 520.0, 241.7, 0.0, 0.0, 1.0]}
      distortion_model: plumb_bob
      distortion_coefficients: {rows: 1, cols: 5, data: [0.0, 0.0, 0.0, 0.0, 0.0]}
    pose: {position: [-3.9, -1.9, 2.9], look_at: [0.0, 0.0, 0.8]}
  - name: cam_wall_low
    camera_info:
      image_width: 640
      image_height: 480
      camera_matrix: {rows: 3, cols: 3, data: [430.0, 0.0, 321.0, 0.0, 430.0, 238.0, 0.0, 0.0, 1.0]}
      distortion_model: plumb_bob
      distortion_coefficients: {rows: 1, cols: 5, data: [0.0, 0.0, 0.0, 0.0, 0.0]}
    pose: {position: [-2.2, -1.9, 1.1], look_at: [0.3, 0.0, 0.95]}
