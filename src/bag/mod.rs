//! MCAP bags in rosbag2's conventions.
