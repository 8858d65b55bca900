# Reduced copy of index-v4.yaml of the rosdistro snapshot (see README.md here)
distributions:
  jazzy:
    distribution:
    - jazzy/distribution.yaml
    distribution_status: active
    distribution_type: ros2
    python_version: 3
type: index
version: 4
