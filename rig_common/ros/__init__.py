"""The rclpy glue of the shared layer: the node base, parameter binding, QoS, diagnostics, the
generic controller node, the hostings, the recorder, replay and the Foxglove bridge."""
