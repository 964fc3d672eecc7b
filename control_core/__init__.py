"""Control laws and blocks that more than one chapter uses, above the robot models and below the
simulators and the chapters: the two-layer neural network of (3.10)-(3.16), chapter 3's
feedforward and chapter 4's RISE joint controller's. Plain numpy, no ROS; imports nothing of
the chapters, the simulators or the shared ROS layer."""
