"""silpose_ros: markerless human motion capture from multi-camera silhouettes by simulated annealing."""
__version__ = "0.1.0"
