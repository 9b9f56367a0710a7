#!/usr/bin/env python3
"""Independent encodings for newheel's ROS 2 tests (schemas/tests/ros2.rs).

Run: pip install rosbags xxhash eclipse-zenoh==1.10.2; python3 fixtures.py
It prints, for each message, the CDR bytes rosbags writes (store
ROS2_JAZZY), the REP-2016 hash rosbags computes from the type description,
the XXH3-128 GID of a token, and the 33-byte attachment zenoh-ext's own
serializer writes. The hex in ros2.rs was pasted from its output.
"""
import xxhash
from rosbags.typesys import Stores, get_typestore
from zenoh.ext import z_serialize, Int64

ts = get_typestore(Stores.ROS2_JAZZY)
T = ts.types


def hexof(msg, name):
    return bytes(ts.serialize_cdr(msg, name)).hex()


stamp = T['builtin_interfaces/msg/Time'](sec=12, nanosec=500000000)
hdr = T['std_msgs/msg/Header'](stamp=stamp, frame_id='odom')
v = T['geometry_msgs/msg/Vector3']
twist = T['geometry_msgs/msg/Twist'](linear=v(x=0.5, y=-0.25, z=0.0), angular=v(x=0.0, y=0.0, z=0.125))
print('twist', hexof(twist, 'geometry_msgs/msg/Twist'))
ts_msg = T['geometry_msgs/msg/TwistStamped'](header=T['std_msgs/msg/Header'](stamp=stamp, frame_id='base_link'), twist=twist)
print('twist_stamped', hexof(ts_msg, 'geometry_msgs/msg/TwistStamped'))
import numpy as np
q = T['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0)
pose = T['geometry_msgs/msg/Pose'](position=T['geometry_msgs/msg/Point'](x=1.0, y=2.0, z=0.0), orientation=q)
cov = np.zeros(36)
cov[0] = 0.01
cov[35] = 0.02
odom = T['nav_msgs/msg/Odometry'](
    header=hdr, child_frame_id='base_link',
    pose=T['geometry_msgs/msg/PoseWithCovariance'](pose=pose, covariance=cov),
    twist=T['geometry_msgs/msg/TwistWithCovariance'](twist=twist, covariance=cov))
print('odometry', hexof(odom, 'nav_msgs/msg/Odometry'))
tfs = T['geometry_msgs/msg/TransformStamped'](header=hdr, child_frame_id='base_link',
    transform=T['geometry_msgs/msg/Transform'](translation=v(x=1.0, y=2.0, z=0.0), rotation=q))
print('tf', hexof(T['tf2_msgs/msg/TFMessage'](transforms=[tfs]), 'tf2_msgs/msg/TFMessage'))
js = T['sensor_msgs/msg/JointState'](header=T['std_msgs/msg/Header'](stamp=stamp, frame_id=''),
    name=['w1_steer_joint', 'w1_drive_joint'], position=np.array([0.5, 10.0]), velocity=np.array([0.0, 2.0]), effort=np.array([], dtype=np.float64))
print('joint_state', hexof(js, 'sensor_msgs/msg/JointState'))
print('string', hexof(T['std_msgs/msg/String'](data='<robot name="r1"/>'), 'std_msgs/msg/String'))
st = T['diagnostic_msgs/msg/DiagnosticStatus'](level=1, name='r1/w3', message='drive failed', hardware_id='w3',
    values=[T['diagnostic_msgs/msg/KeyValue'](key='drive_failed', value='true')])
print('diagnostics', hexof(T['diagnostic_msgs/msg/DiagnosticArray'](header=hdr, status=[st]), 'diagnostic_msgs/msg/DiagnosticArray'))
for name in ['geometry_msgs/msg/Twist', 'geometry_msgs/msg/TwistStamped', 'nav_msgs/msg/Odometry', 'tf2_msgs/msg/TFMessage',
             'sensor_msgs/msg/JointState', 'std_msgs/msg/String', 'diagnostic_msgs/msg/DiagnosticArray']:
    print('hash', name, ts.hash_rihs01(name))
token = '@ros2_lv/0/aac3178e146ba6f1fc6e6a4085074494/0/10/MP/%/%/talker/%chatter/std_msgs::msg::dds_::String_/RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18/::,7:,:,:,,'
h = xxhash.xxh3_128_intdigest(token.encode())
gid = (h & ((1 << 64) - 1)).to_bytes(8, 'little') + (h >> 64).to_bytes(8, 'little')
print('gid', gid.hex())
print('attachment', z_serialize((Int64(7), Int64(1700000000123456789), gid)).to_bytes().hex())
