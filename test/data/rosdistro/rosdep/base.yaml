# Reduced copy of rosdep/base.yaml of the rosdistro snapshot (see README.md here)
{}
