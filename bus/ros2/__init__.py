"""ROS 2 on our zenoh bus, in rmw_zenoh's wire format, with no ROS 2 installed.

`wire` names things as rmw_zenoh does (keys, liveliness tokens, QoS strings, the attachment),
`cdr` is the one module that imports the CDR library (rosbags), `node` puts ROS 2 publishers,
subscriptions, service clients and servers on a `bus.protocols.WireBus`, `action` builds an
action client from those, and `convert` maps our bus messages to ROS 2 messages and back.
docs/ros2.md has the topic table.
"""
