"""The loop as a graph of blocks (ROS-free): ports and step semantics, the default CNS,
the configuration schema, and the offline executor."""
