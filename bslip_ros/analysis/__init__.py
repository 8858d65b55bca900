"""ROS-free analyses built on the model: branch continuation, stability ranges, motor noise
and veering ensembles, and the paper's Discussion predictions (docs/continuation.md,
docs/veer.md)."""
