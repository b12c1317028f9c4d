"""deepc_ros: data-driven predictive control of buildings (ARX-MPC and OP/BL/IV DeePC) with ROS 2 nodes."""
__version__ = "0.1.0"
