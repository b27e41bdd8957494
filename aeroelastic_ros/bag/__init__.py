"""rosbag2-compatible MCAP bags: message definitions, QoS metadata, writing, reading, replay."""
