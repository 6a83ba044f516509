# The silpose_ros avatar: an articulated human of tapered capsules.
#
# One file is the whole model: the estimator, the renderer and the URDF (urdf/silpose_avatar.urdf,
# `silpose urdf`) are all generated from it, so JointState names always equal URDF joint names.
#
# Units and frames follow REP 103: metres, radians, x forward, y left, z up. All lengths are given for a
# person of `nominal_height` and scale linearly with the body height chosen at run time.
#
# joints: in topological order (a joint's parent link is `world` or the child of an earlier joint).
#   type      prismatic | revolute (every listed joint is one estimated degree of freedom)
#   origin    position of the joint frame in the parent link frame at zero joint value [m]
#   axis      joint axis in the joint frame (unit vector)
#   limits    [lower, upper] in m or rad; prismatic limits scale with height except for root_x/root_y,
#             which are room coordinates (`scale: false`)
#   default   the start pose the estimator uses before it has seen anything
#   step      typical small move of the annealing generator (m or rad), before temperature scaling
# parts: tapered capsules = convex hull of two spheres, given in the frame of `link`:
#   [x, y, z, radius] for each end.
# keypoints: the 12 points of the paper's positional residual, each a point in a link frame.
# shape: the body's dimensions that `silpose fit-body` may change (silpose_ros/core/body_fit.py):
#   height    the body height, m (default nominal_height; `body_height` > 0 overrides it at run time)
#   the rest  factors on the geometry above (value 1 = as given), within `bounds` (default
#             [0.75, 1.25]): a segment length stretches its link frame along `axis` over `span`
#             (nominal coordinates [start, end]): points inside the span scale from `start`,
#             points beyond `end` (a hand, a foot, a child joint) move with the end, points before
#             `start` stay; `mirror` stretches the mirrored span too (a width about the midline).
#             `radius` scales the radii of the parts named. `{side}` stands for left and right,
#             which share one value unless the entry says `symmetric: false`.
name: silpose_avatar
nominal_height: 1.75
world_frame: world
joints:
  - {name: root_x, type: prismatic, parent: world, child: root_x_link, origin: [0, 0, 0], axis: [1, 0, 0],
     limits: [-4.0, 4.0], scale: false, default: 0.0, step: 0.05}
  - {name: root_y, type: prismatic, parent: root_x_link, child: root_y_link, origin: [0, 0, 0], axis: [0, 1, 0],
     limits: [-2.0, 2.0], scale: false, default: 0.0, step: 0.05}
  - {name: root_z, type: prismatic, parent: root_y_link, child: root_z_link, origin: [0, 0, 0], axis: [0, 0, 1],
     limits: [0.50, 1.10], default: 0.93, step: 0.03}
  - {name: root_yaw, type: revolute, parent: root_z_link, child: pelvis, origin: [0, 0, 0], axis: [0, 0, 1],
     limits: [-3.14159, 3.14159], default: 0.0, step: 0.15}
  - {name: spine_pitch, type: revolute, parent: pelvis, child: spine_pitch_link, origin: [0, 0, 0.05],
     axis: [0, 1, 0], limits: [-0.35, 1.2], default: 0.0, step: 0.1}
  - {name: spine_roll, type: revolute, parent: spine_pitch_link, child: spine_roll_link, origin: [0, 0, 0],
     axis: [1, 0, 0], limits: [-0.5, 0.5], default: 0.0, step: 0.08}
  - {name: spine_yaw, type: revolute, parent: spine_roll_link, child: torso, origin: [0, 0, 0],
     axis: [0, 0, 1], limits: [-0.7, 0.7], default: 0.0, step: 0.1}
  - {name: neck_pitch, type: revolute, parent: torso, child: head, origin: [0, 0, 0.49],
     axis: [0, 1, 0], limits: [-0.6, 0.8], default: 0.0, step: 0.1}
  - {name: left_shoulder_pitch, type: revolute, parent: torso, child: left_shoulder_pitch_link,
     origin: [0, 0.175, 0.455], axis: [0, -1, 0], limits: [-1.0, 3.0], default: 0.0, step: 0.15}
  - {name: left_shoulder_roll, type: revolute, parent: left_shoulder_pitch_link, child: left_shoulder_roll_link,
     origin: [0, 0, 0], axis: [1, 0, 0], limits: [-0.3, 2.8], default: 0.15, step: 0.15}
  - {name: left_shoulder_yaw, type: revolute, parent: left_shoulder_roll_link, child: left_upper_arm,
     origin: [0, 0, 0], axis: [0, 0, 1], limits: [-1.3, 1.3], default: 0.0, step: 0.15}
  - {name: left_elbow, type: revolute, parent: left_upper_arm, child: left_forearm, origin: [0, 0, -0.325],
     axis: [0, -1, 0], limits: [0.0, 2.5], default: 0.2, step: 0.15}
  - {name: right_shoulder_pitch, type: revolute, parent: torso, child: right_shoulder_pitch_link,
     origin: [0, -0.175, 0.455], axis: [0, -1, 0], limits: [-1.0, 3.0], default: 0.0, step: 0.15}
  - {name: right_shoulder_roll, type: revolute, parent: right_shoulder_pitch_link, child: right_shoulder_roll_link,
     origin: [0, 0, 0], axis: [-1, 0, 0], limits: [-0.3, 2.8], default: 0.15, step: 0.15}
  - {name: right_shoulder_yaw, type: revolute, parent: right_shoulder_roll_link, child: right_upper_arm,
     origin: [0, 0, 0], axis: [0, 0, -1], limits: [-1.3, 1.3], default: 0.0, step: 0.15}
  - {name: right_elbow, type: revolute, parent: right_upper_arm, child: right_forearm, origin: [0, 0, -0.325],
     axis: [0, -1, 0], limits: [0.0, 2.5], default: 0.2, step: 0.15}
  - {name: left_hip_pitch, type: revolute, parent: pelvis, child: left_hip_pitch_link, origin: [0, 0.09, 0],
     axis: [0, -1, 0], limits: [-0.5, 2.0], default: 0.0, step: 0.12}
  - {name: left_hip_roll, type: revolute, parent: left_hip_pitch_link, child: left_thigh, origin: [0, 0, 0],
     axis: [1, 0, 0], limits: [-0.4, 0.9], default: 0.05, step: 0.08}
  - {name: left_knee, type: revolute, parent: left_thigh, child: left_shin, origin: [0, 0, -0.43],
     axis: [0, 1, 0], limits: [0.0, 2.4], default: 0.1, step: 0.12}
  - {name: right_hip_pitch, type: revolute, parent: pelvis, child: right_hip_pitch_link, origin: [0, -0.09, 0],
     axis: [0, -1, 0], limits: [-0.5, 2.0], default: 0.0, step: 0.12}
  - {name: right_hip_roll, type: revolute, parent: right_hip_pitch_link, child: right_thigh, origin: [0, 0, 0],
     axis: [-1, 0, 0], limits: [-0.4, 0.9], default: 0.05, step: 0.08}
  - {name: right_knee, type: revolute, parent: right_thigh, child: right_shin, origin: [0, 0, -0.43],
     axis: [0, 1, 0], limits: [0.0, 2.4], default: 0.1, step: 0.12}
parts:
  - {name: pelvis, link: pelvis, a: [0, -0.085, -0.01, 0.115], b: [0, 0.085, -0.01, 0.115]}
  - {name: abdomen, link: torso, a: [0, 0, 0.0, 0.125], b: [0, 0, 0.20, 0.13]}
  - {name: chest, link: torso, a: [0, -0.075, 0.33, 0.13], b: [0, 0.075, 0.33, 0.13]}
  - {name: head, link: head, a: [0, 0, 0.04, 0.055], b: [0.015, 0, 0.16, 0.10]}
  - {name: left_upper_arm, link: left_upper_arm, a: [0, 0, 0, 0.05], b: [0, 0, -0.325, 0.04]}
  - {name: left_forearm, link: left_forearm, a: [0, 0, 0, 0.04], b: [0, 0, -0.255, 0.03]}
  - {name: left_hand, link: left_forearm, a: [0, 0, -0.255, 0.035], b: [0, 0, -0.39, 0.03]}
  - {name: right_upper_arm, link: right_upper_arm, a: [0, 0, 0, 0.05], b: [0, 0, -0.325, 0.04]}
  - {name: right_forearm, link: right_forearm, a: [0, 0, 0, 0.04], b: [0, 0, -0.255, 0.03]}
  - {name: right_hand, link: right_forearm, a: [0, 0, -0.255, 0.035], b: [0, 0, -0.39, 0.03]}
  - {name: left_thigh, link: left_thigh, a: [0, 0, 0, 0.085], b: [0, 0, -0.43, 0.055]}
  - {name: left_shin, link: left_shin, a: [0, 0, 0, 0.052], b: [0, 0, -0.43, 0.04]}
  - {name: left_foot, link: left_shin, a: [-0.03, 0, -0.465, 0.035], b: [0.16, 0, -0.475, 0.025]}
  - {name: right_thigh, link: right_thigh, a: [0, 0, 0, 0.085], b: [0, 0, -0.43, 0.055]}
  - {name: right_shin, link: right_shin, a: [0, 0, 0, 0.052], b: [0, 0, -0.43, 0.04]}
  - {name: right_foot, link: right_shin, a: [-0.03, 0, -0.465, 0.035], b: [0.16, 0, -0.475, 0.025]}
shape:
  - {name: height, value: 1.75, bounds: [0.8, 2.4]}
  - {name: trunk, stretch: [{link: pelvis, axis: z, span: [0, 0.05]},
                            {link: torso, axis: z, span: [0, 0.455]}]}
  - {name: neck_head, stretch: [{link: head, axis: z, span: [0, 0.16]}]}
  - {name: upper_arm, stretch: [{link: '{side}_upper_arm', axis: z, span: [0, -0.325]}]}
  - {name: forearm, stretch: [{link: '{side}_forearm', axis: z, span: [0, -0.255]}]}
  - {name: thigh, stretch: [{link: '{side}_thigh', axis: z, span: [0, -0.43]}]}
  - {name: shin, stretch: [{link: '{side}_shin', axis: z, span: [0, -0.43]}]}
  - {name: foot, stretch: [{link: '{side}_shin', axis: x, span: [0, 0.16]}]}
  - {name: shoulder_width, stretch: [{link: torso, axis: y, span: [0, 0.175], mirror: true}]}
  - {name: hip_width, stretch: [{link: pelvis, axis: y, span: [0, 0.09], mirror: true}]}
  - {name: trunk_radius, radius: [pelvis, abdomen, chest]}
  - {name: head_radius, radius: [head]}
  - {name: arm_radius, radius: ['{side}_upper_arm', '{side}_forearm', '{side}_hand']}
  - {name: leg_radius, radius: ['{side}_thigh', '{side}_shin', '{side}_foot']}
keypoints:
  - {name: head, link: head, point: [0.01, 0, 0.14]}
  - {name: left_shoulder, link: left_upper_arm, point: [0, 0, 0]}
  - {name: right_shoulder, link: right_upper_arm, point: [0, 0, 0]}
  - {name: left_elbow, link: left_forearm, point: [0, 0, 0]}
  - {name: right_elbow, link: right_forearm, point: [0, 0, 0]}
  - {name: left_hand, link: left_forearm, point: [0, 0, -0.33]}
  - {name: right_hand, link: right_forearm, point: [0, 0, -0.33]}
  - {name: hip, link: pelvis, point: [0, 0, 0]}
  - {name: left_knee, link: left_shin, point: [0, 0, 0]}
  - {name: right_knee, link: right_shin, point: [0, 0, 0]}
  - {name: left_foot, link: left_shin, point: [0, 0, -0.43]}
  - {name: right_foot, link: right_shin, point: [0, 0, -0.43]}
