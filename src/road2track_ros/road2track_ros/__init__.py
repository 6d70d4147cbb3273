"""ROS 2 helpers shared by the suite's nodes: topic names, QoS, declared parameters, main()."""
