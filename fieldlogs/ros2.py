"""ROS 2 message definitions of the field-log format (fieldlogs-format.md, encoding 3).

The text ``mcap_ros2.writer.Writer.register_msgdef`` needs to write these messages;
the reader decodes with the definitions stored in each file.
"""

FLOAT64 = "float64 data\n"

JOINT_STATE = """std_msgs/Header header
string[] name
float64[] position
float64[] velocity
float64[] effort
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
"""
