"""rosbag2-layout MCAP bags: writer, reader (finalised and killed files), metadata.yaml."""
