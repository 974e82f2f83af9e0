# OAK-D Pro (depthai_ros_driver 2.12.2, Jazzy) as the seed configured it (report chapter 1.1,
# conf/camera.conf.yaml): RGBD pipeline, synchronised streams, 10 fps, RGB preview 400 x 400
# without keeping the preview aspect ratio (the 4:3 sensor is squashed into a square: fx != fy),
# stereo 1280 x 720, HIGH_ACCURACY preset, DISPARITY_96, subpixel, depth aligned to RGB.
# (The seed's stereo.i_fps and use_filters are not parameters of depthai-ros 2.12.2.)
# For the TurtleBot4's own camera node /oakd (turtlebot4_bringup runs it with the RGB pipeline and a
# 250 px preview: no /oakd/stereo/image_raw): apply these on the robot as the README says
# ("On the robot": ros2 param load /oakd ros/params/oakd.yaml, then /oakd/stop_camera and
# /oakd/start_camera). The launch's own camera node (own_camera:=true) reads the same file.
# Topics used by cone-mission: oakd/rgb/preview/image_raw, oakd/stereo/image_raw,
# oakd/rgb/preview/camera_info (under the robot's namespace).
/**/oakd:
  ros__parameters:
    camera:
      i_pipeline_type: RGBD
      i_nn_type: none
      i_enable_sync: true
      i_usb_speed: SUPER_PLUS
    rgb:
      i_fps: 10.0
      i_enable_preview: true
      i_preview_size: 400          # square preview 400 x 400 (older drivers: i_preview_width/height)
      i_preview_width: 400
      i_preview_height: 400
      i_keep_preview_aspect_ratio: false
      i_publish_topic: true
    stereo:
      i_width: 1280
      i_height: 720
      i_depth_preset: HIGH_ACCURACY
      i_disparity_width: DISPARITY_96
      i_subpixel: true
      i_align_depth: true
      i_depth_filter_size: 0       # no filters
      i_publish_topic: true
