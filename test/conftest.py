"""What the tests share. Folders follow the package's layers (core, pipeline, sim, bag, ros, offline, tools);
``pytest test/core test/pipeline`` runs the ROS-free tests alone. This folder is on sys.path (pytest puts a
conftest's folder there), so every test imports ``ros_helpers`` by name."""
