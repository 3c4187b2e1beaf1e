"""The frame graph: wired pass instances on one session's GPU resources, allocated, set up,
run per frame and released. It knows passes only through passes/base.py's contract."""
