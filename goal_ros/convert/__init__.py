"""Every numpy <-> ROS message conversion of the project (no sensor_msgs_py, no cv_bridge).

Large arrays are assigned as ``array.array`` (the rosidl fast path) and read with
``np.frombuffer``. Each conversion raises a ``ConversionError`` subclass with a message that
names the field and what was expected.
"""

from goal_ros.convert.errors import (CameraInfoError, ConversionError, FrameError, GridError,
                                     ImageError, PointCloudError, PoseError, check_frame)
from goal_ros.convert.grid import (OCCUPANCY_CODES, SEMANTIC_KINDS, GridArrays, SemanticImage,
                                   array_to_grid, check_semantic_encoding, geometry_to_info,
                                   grid_to_arrays, image_to_semantic_map, info_to_geometry,
                                   probability_to_grid_values, semantic_encoding,
                                   semantic_map_to_image, semantic_to_occupancy)
from goal_ros.convert.image import (array_to_image, camera_info_to_intrinsics,
                                    check_color_image, check_depth_image,
                                    depth_m_to_image, encoding_layout, image_to_array,
                                    image_to_depth_m, image_to_rgb, intrinsics_to_camera_info)
from goal_ros.convert.objects import (OBJECT_CELL_DTYPE, SEMANTIC_INPUTS, SEMANTIC_TOPICS,
                                      ObjectCells, SemanticCells, check_semantic_input,
                                      object_cells, object_cells_to_cloud,
                                      semantic_to_object_cells,
                                      semantic_view)
from goal_ros.convert.pointcloud import (NO_LABEL, CloudArrays, array_to_cloud, arrays_to_cloud,
                                         cloud_dtype, cloud_to_array, cloud_to_arrays,
                                         pack_rgb, unpack_rgb)
from goal_ros.convert.pose import (matrix_to_pose, matrix_to_quaternion, odometry_to_pose2d,
                                   path_to_xy, pose2d_to_odometry, pose2d_to_pose,
                                   pose2d_to_pose_stamped, pose_to_matrix, pose_to_pose2d,
                                   xy_to_path)
from goal_ros.convert.raw_image import RawImage, as_image, parse_raw_image
from goal_ros.convert.stamps import make_header, ns_to_stamp, stamp_to_ns

__all__ = [n for n in dir() if not n.startswith('_')]
